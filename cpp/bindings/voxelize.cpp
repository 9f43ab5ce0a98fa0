// Binding of the mesh voxelizer.
#include "ess/voxelize.hpp"

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

namespace py = pybind11;

void define_voxelize(py::module_& m) {
  m.def("voxelize_triangles", &ess::voxelizeTriangles, py::arg("vertices"), py::arg("faces"),
        py::arg("resolution"), py::call_guard<py::gil_scoped_release>(),
        "Unique OctoMap keys (M, 3) int32 of the voxels that the triangles (vertices (V, 3)\n"
        "float64, faces (F, 3) int64) intersect; a triangle on a voxel face belongs to the\n"
        "voxel above it, as coordToKey's floor.");
}
