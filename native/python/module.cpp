// The private Python module `_flatfit_native`: numpy <-> Eigen conversion, option dicts ->
// Options structs, Result structs -> dicts, C++ exceptions -> Python exceptions. No logic here:
// one bind_xxx(m) per area.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_mesh(py::module_& m);
void bind_fit(py::module_& m);
void bind_export(py::module_& m);

PYBIND11_MODULE(_flatfit_native, m) {
  m.doc() = "flatfit native core (private: use the flatfit package)";
  bind_mesh(m);
  bind_fit(m);
  bind_export(m);
}
