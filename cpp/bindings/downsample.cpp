// Binding of the voxel-centroid downsampling.
#include "ess/downsample.hpp"

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

namespace py = pybind11;

void define_downsample(py::module_& m) {
  m.def("_voxel_centroids", &ess::voxelCentroids, py::arg("points"), py::arg("voxel"),
        py::call_guard<py::gil_scoped_release>(),
        "(M, 3) centroids, one per cell floor(p / voxel) of the finite (N, 3) points, cells in\n"
        "ascending (x, y, z) order, sums in input order: ess.pointcloud.downsample's\n"
        "'centroid' result bit for bit. voxel must be > 0.");
}
