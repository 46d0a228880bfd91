// Python bindings: patch validation.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "flatfit/mesh.h"

namespace py = pybind11;
using namespace flatfit;

void bind_mesh(py::module_& m) {
  m.def(
      "check_patch",
      [](const MatrixX3d& V, const MatrixX3i& F) {
        MeshCheck c;
        Patch p;
        {
          py::gil_scoped_release release;
          try {
            p = makePatch(V, F);
          } catch (const MeshError& e) {
            c = e.check();
          }
        }
        py::dict out;
        out["ok"] = c.ok();
        out["problem"] = problemName(c.problem);
        out["message"] = c.message;
        out["vertices"] = c.vertices;
        out["faces"] = c.faces;
        if (c.ok()) {
          out["num_vertices"] = p.numVertices();
          out["num_faces"] = p.numFaces();
          out["num_edges"] = p.topology.numEdges();
          out["num_boundary_vertices"] = static_cast<int>(p.topology.boundaryLoop.size());
          out["boundary_length"] = boundaryLength(p.V, p.topology.boundaryLoop);
          out["area"] = surfaceArea(p.V, p.F);
          out["diagonal"] = p.diagonal();
        }
        return out;
      },
      py::arg("V"), py::arg("F"),
      "Validates a triangle patch (V: #V x 3 float64, F: #F x 3 int32). Returns a dict with 'ok', "
      "'problem', 'message', offending 'vertices' and 'faces', and counts when valid.");
}
