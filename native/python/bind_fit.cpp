// Python bindings: the fitting pipeline and the metrics of a result.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <set>

#include "flatfit/closest_point.h"
#include "flatfit/metrics.h"
#include "flatfit/pipeline.h"

namespace py = pybind11;
using namespace flatfit;

namespace {

// Reads the options dict; unknown keys are an error so that typos do not pass silently.
FitOptions fitOptionsFrom(const py::dict& d) {
  FitOptions o;
  static const std::set<std::string> known = {"method", "max_strain", "fit_tolerance", "w1", "w2",
                                              "bending", "fit_max_steps", "perturbations", "seed",
                                              "perturb_magnitude", "anchors", "threads",
                                              "constrained_stages", "remesh_levels",
                                              "inflation_levels", "strain_measure", "warp", "weft",
                                              "shear_degrees", "grain_degrees", "up", "seam_edges",
                                              "seam_strain"};
  for (const auto& kv : d) {
    const auto key = kv.first.cast<std::string>();
    if (!known.count(key)) throw py::value_error("unknown fit option '" + key + "'");
  }
  if (d.contains("method")) o.method = d["method"].cast<std::string>();
  if (d.contains("max_strain")) o.maxStrain = d["max_strain"].cast<double>();
  if (d.contains("strain_measure")) o.strainMeasure = d["strain_measure"].cast<std::string>();
  if (d.contains("warp")) o.woven.warp = d["warp"].cast<double>();
  if (d.contains("weft")) o.woven.weft = d["weft"].cast<double>();
  if (d.contains("shear_degrees")) o.woven.shearDegrees = d["shear_degrees"].cast<double>();
  if (d.contains("grain_degrees")) o.woven.grainDegrees = d["grain_degrees"].cast<double>();
  if (d.contains("up")) {
    const auto up = d["up"].cast<std::vector<double>>();
    if (up.size() != 3) throw py::value_error("up must be 3 numbers");
    o.woven.up = Eigen::Vector3d(up[0], up[1], up[2]);
  }
  if (d.contains("fit_tolerance")) o.fit.strainTolerance = d["fit_tolerance"].cast<double>();
  if (d.contains("w1")) o.fit.fitWeight = d["w1"].cast<double>();
  if (d.contains("w2")) o.fit.boundaryWeight = d["w2"].cast<double>();
  if (d.contains("bending")) o.fit.bendingStiffness = d["bending"].cast<double>();
  if (d.contains("fit_max_steps")) o.fit.maxSteps = d["fit_max_steps"].cast<int>();
  if (d.contains("perturbations")) o.perturbations = d["perturbations"].cast<int>();
  if (d.contains("seed")) o.perturb.seed = d["seed"].cast<std::uint64_t>();
  if (d.contains("perturb_magnitude")) o.perturb.magnitude = d["perturb_magnitude"].cast<double>();
  if (d.contains("anchors")) o.perturb.anchors = d["anchors"].cast<int>();
  if (d.contains("threads")) o.threads = d["threads"].cast<int>();
  if (d.contains("seam_edges")) o.seamEdges = d["seam_edges"].cast<std::vector<std::array<int, 2>>>();
  if (d.contains("seam_strain")) o.seamStrain = d["seam_strain"].cast<double>();
  if (d.contains("constrained_stages")) o.constrainedFit.stages = d["constrained_stages"].cast<int>();
  if (d.contains("remesh_levels")) o.multiscale.refinement.remeshLevels = d["remesh_levels"].cast<int>();
  if (d.contains("inflation_levels"))
    o.multiscale.refinement.inflationLevels = d["inflation_levels"].cast<int>();
  return o;
}

py::dict metricsDict(const Metrics& m, const MatrixX3i& F) {
  py::dict d;
  d["max_strain"] = m.maxStrain;
  d["mean_strain"] = m.meanStrain;
  d["shape_error"] = m.shape.mean;
  d["shape_error_over_diagonal"] = m.shape.meanOverDiagonal;
  d["max_distance_m_to_p"] = m.shape.maxMToP;
  d["max_distance_p_to_m"] = m.shape.maxPToM;
  d["boundary_gap"] = m.boundaryGap;
  d["flipped"] = m.pattern.flipped;
  d["degenerate"] = m.pattern.degenerate;
  d["overlaps"] = m.pattern.overlaps;
  d["max_principal_strain"] = m.maxPrincipalStrain;
  d["max_warp"] = m.maxWarp;  // woven strains with the grain along +v
  d["max_weft"] = m.maxWeft;
  d["max_shear_degrees"] = m.maxShearDegrees;
  d["warp_strain"] = m.woven.warp;  // #F, signed
  d["weft_strain"] = m.woven.weft;
  d["shear_degrees"] = m.woven.shearDegrees;
  d["vertex_warp"] = vertexMaxStrain(m.woven.warp.cwiseAbs(), F, m.numVertices);  // #V, magnitudes
  d["vertex_weft"] = vertexMaxStrain(m.woven.weft.cwiseAbs(), F, m.numVertices);
  d["vertex_shear_degrees"] = vertexMaxStrain(m.woven.shearDegrees.cwiseAbs(), F, m.numVertices);
  d["mean_principal_strain"] = m.meanPrincipalStrain;
  d["principal_strain"] = m.principalStrain;  // #F
  d["pattern_area"] = m.patternArea;          // #F
  d["vertex_principal_strain"] = vertexMaxStrain(m.principalStrain, F, m.numVertices);
  d["vertex_strain"] = vertexMaxStrain(m.edgeStrain, m.edges, m.numVertices);
  d["vertex_distance"] = m.shape.distances;
  d["edges"] = m.edges;
  d["edge_strain"] = m.edgeStrain;
  return d;
}

// The fit() return value: M, D, faces, stages and the metrics recomputed from the result.
py::dict resultDict(const Patch& P, const FitResult& r, const Metrics& metrics) {
  py::dict out;
  out["V"] = r.V;
  out["U"] = r.U;
  out["F"] = r.F;
  out["input_index"] = P.inputIndex;
  out["angle_residual"] = r.angleResidual;
  out["seconds"] = r.seconds;
  out["fl_mesh_won"] = r.flMeshWon;
  out["own_mesh_try"] = r.ownMeshTry;
  py::list stages;
  for (const auto& s : r.stages) {
    py::dict st;
    st["name"] = s.name;
    st["iterations"] = s.iterations;
    st["seconds"] = s.seconds;
    st["shape_error_over_diagonal"] = s.error;
    st["max_strain"] = s.maxStrain;
    st["mean_strain"] = s.meanStrain;
    stages.append(st);
  }
  out["stages"] = stages;
  out["metrics"] = metricsDict(metrics, r.F);
  out["strain_measure"] = r.strainMeasure;
  return out;
}

// The options with their seam edges in P's numbering (makePatch drops unused vertices).
FitOptions inPatchNumbering(FitOptions o, const Patch& P) {
  if (o.seamEdges.empty()) return o;
  int most = 0;
  for (int v : P.inputIndex) most = std::max(most, v);
  std::vector<int> local(static_cast<std::size_t>(most) + 1, -1);
  for (std::size_t k = 0; k < P.inputIndex.size(); ++k) local[P.inputIndex[k]] = static_cast<int>(k);
  for (auto& e : o.seamEdges)
    for (int& v : e) {
      if (v < 0 || v > most || local[v] < 0)
        throw std::invalid_argument("seam_edges: vertex " + std::to_string(v) + " is not a vertex of the patch");
      v = local[v];
    }
  return o;
}

}  // namespace

void bind_fit(py::module_& m) {
  static py::exception<FitError> fitError(m, "FitError", PyExc_RuntimeError);
  static py::exception<Cancelled> cancelled(m, "Cancelled", PyExc_RuntimeError);
  static py::exception<MeshError> meshError(m, "MeshError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const MeshError& e) {
      // args: (message, problem, vertices, faces)
      py::tuple args = py::make_tuple(e.what(), problemName(e.check().problem), e.check().vertices,
                                      e.check().faces);
      PyErr_SetObject(meshError.ptr(), args.ptr());
    } catch (const Cancelled& e) {
      cancelled(e.what());
    } catch (const FitError& e) {
      fitError(e.what());
    }
  });

  m.def(
      "fit",
      [](const MatrixX3d& V, const MatrixX3i& F, const py::dict& options,
         std::function<bool(const std::string&, double, int, int)> progress) {
        const FitOptions o = fitOptionsFrom(options);
        ProgressCallback callback;
        if (progress)
          callback = [progress](const ProgressInfo& info) {
            py::gil_scoped_acquire gil;
            return progress(info.stage, info.fraction, info.candidate, info.candidates);
          };
        Patch P;
        FitResult r;
        Metrics metrics;
        std::string failure;  // a missed limit with a closest valid result: r is that result
        {
          py::gil_scoped_release release;
          P = makePatch(V, F);
          try {
            r = fit(P, inPatchNumbering(o, P), callback);
          } catch (const FitError& e) {
            if (!e.bestEffort) throw;
            failure = e.what();
            r = *e.bestEffort;
          }
          const ClosestPointQuery onP(P.V, P.F);
          metrics = evaluateResult(P, onP, r.V, r.U, r.F);
        }
        py::dict out = resultDict(P, r, metrics);
        if (failure.empty()) return out;
        // FitError(message) with .best_effort: the closest valid result, over the limit.
        py::object error = py::reinterpret_borrow<py::object>(fitError.ptr())(failure);
        error.attr("best_effort") = out;
        PyErr_SetObject(fitError.ptr(), error.ptr());
        throw py::error_already_set();
      },
      py::arg("V"), py::arg("F"), py::arg("options") = py::dict(), py::arg("progress") = nullptr,
      "Fits a strain-controlled flattenable mesh to the patch (V, F). options: method ('fl' or "
      "'direct'), max_strain, fit_tolerance, w1, w2, bending, fit_max_steps, perturbations, seed, "
      "perturb_magnitude, anchors, threads, constrained_stages, remesh_levels, inflation_levels, "
      "seam_edges (input vertex pairs of boundary edges held to their 3D length), seam_strain. "
      "progress(stage, "
      "fraction, candidate, candidates) -> bool, False cancels (raises Cancelled). Returns V, U, F "
      "(compact: rows follow input_index), stages and metrics recomputed from the result. Raises "
      "MeshError (message, problem, vertices, faces) for a bad patch, FitError when the result "
      "cannot meet its promises; where only the strain limit was missed, its best_effort holds "
      "the closest valid result (the same dict, over the limit).");

  m.def(
      "keeps_seams",
      [](int numFaces, const py::dict& options) { return keepsSeams(numFaces, fitOptionsFrom(options)); },
      py::arg("num_faces"), py::arg("options"),
      "whether fit() with these options keeps seam_edges on a patch of num_faces faces (else it refuses them)");
  m.def(
      "runs_multiscale",
      [](int numFaces, const std::string& method) {
        FitOptions o;
        o.method = method;
        return runsMultiscale(numFaces, o);
      },
      py::arg("num_faces"), py::arg("method"),
      "whether fit() with this method (and the default threshold) runs method multiscale on a patch "
      "of num_faces faces");
  // module_local: the add-on may load a second copy of this module (installed from its zip).
  py::class_<RunProgress>(m, "RunProgress", py::module_local(),
                          "One percentage for a whole fit from its stages' fractions (progress.h)")
      .def(py::init<const std::string&>(), py::arg("kind"))  // "fl", "direct", "multiscale"
      .def("update", &RunProgress::update, py::arg("stage"), py::arg("fraction"))
      .def_property_readonly("fraction", &RunProgress::fraction)
      .def("seconds_left", &RunProgress::secondsLeft, py::arg("elapsed"));
  m.attr("MIN_STRAIN_LIMIT") = kMinStrainLimit;
  m.attr("MAX_STRAIN_LIMIT") = kMaxStrainLimit;
  m.def("strain_limit_range", &strainLimitRange,
        "The strain limits every interface accepts, in words: 'a fraction between 0.0001 and 0.5, ...'.");
  m.def("parse_strain_limit", &parseStrainLimit, py::arg("text"),  // std::invalid_argument: ValueError
      "The strain limit of a fraction ('0.05') or a percentage ('5%'); ValueError saying what is "
      "allowed where it is neither or out of range.");

  m.def(
      "metrics",
      [](const MatrixX3d& PV, const MatrixX3i& PF, const MatrixX3d& V, const MatrixX2d& U,
         const MatrixX3i& F) {
        Metrics r;
        {
          py::gil_scoped_release release;
          const Patch P = makePatch(PV, PF);
          const ClosestPointQuery onP(P.V, P.F);
          r = evaluateResult(P, onP, V, U, F);
        }
        return metricsDict(r, F);
      },
      py::arg("P_V"), py::arg("P_F"), py::arg("V"), py::arg("U"), py::arg("F"),
      "All metrics (docs/metrics.md) of a result (V, U, F) against the patch P.");
}
