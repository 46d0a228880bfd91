# libFuzzer targets (ISSUE 9), built only with -DFLATFIT_BUILD_FUZZ=ON in a clang build folder:
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DFLATFIT_BUILD_FUZZ=ON \
#         -DFLATFIT_BUILD_TESTS=OFF -DFLATFIT_BUILD_PYTHON=OFF -DFLATFIT_BUILD_BENCH=OFF
# (scripts/fuzz.sh does this and runs each target for a bounded time). The library's objects are
# instrumented for coverage (fuzzer-no-link) and checked by ASan + UBSan; one executable per
# native/fuzz/*_fuzz.cpp.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FLATFIT_BUILD_FUZZ needs clang++ (libFuzzer): configure a separate build folder "
                      "with -DCMAKE_CXX_COMPILER=clang++ (scripts/fuzz.sh does this)")
endif()
set(FLATFIT_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined)
target_compile_options(flatfit_objects PUBLIC -fsanitize=fuzzer-no-link ${FLATFIT_FUZZ_SANITIZERS}
                       -fno-omit-frame-pointer -g)
target_link_options(flatfit_objects PUBLIC ${FLATFIT_FUZZ_SANITIZERS})
file(GLOB FLATFIT_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
foreach(src ${FLATFIT_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE flatfit_objects)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
