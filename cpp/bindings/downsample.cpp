// Binding of the voxel-centroid downsampling.
#include "ess/downsample.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <vector>

namespace py = pybind11;

void define_downsample(py::module_& m) {
  m.def("_voxel_centroids", &ess::voxelCentroids, py::arg("points"), py::arg("voxel"),
        py::call_guard<py::gil_scoped_release>(),
        "(M, 3) centroids, one per cell floor(p / voxel) of the finite (N, 3) points, cells in\n"
        "ascending (x, y, z) order, sums in input order: ess.pointcloud.downsample's\n"
        "'centroid' result bit for bit. voxel must be > 0.");
  m.def(
      "_first_per_voxel",
      [](const ess::PointsRef& points, double voxel) {
        std::vector<int64_t> rows;
        {
          py::gil_scoped_release release;
          rows = ess::firstPerVoxel(points, voxel);
        }
        py::array_t<int64_t> out(rows.size());
        std::copy(rows.begin(), rows.end(), out.mutable_data());
        return out;
      },
      py::arg("points"), py::arg("voxel"),
      "(M,) int64 rows, ascending, of the first finite point of each cell floor(p / voxel):\n"
      "ess.pointcloud.first_per_voxel's result. voxel must be > 0.");
}
