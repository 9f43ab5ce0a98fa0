// ess._core._SurfelField: rays that end on the surface inside their voxel.
#include "ess/surface_rays.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <vector>

namespace py = pybind11;

void define_surface_rays(py::module_& m) {
  py::class_<ess::SurfelField>(m, "_SurfelField")
      .def(py::init<const ess::DenseGrid&, const ess::PointsRef&, const ess::PointsRef&,
                    const ess::PointsRef&>(),
           py::arg("grid"), py::arg("centres"), py::arg("centroids"), py::arg("normals"),
           py::keep_alive<1, 2>())  // the field reads the grid
      .def(
          "cast_hits",
          [](const ess::SurfelField& f, const Eigen::Vector3d& origin,
             const ess::PointsRef& directions, double max_range, int max_continue, int threads) {
            const Eigen::Index n = directions.rows();
            std::vector<uint8_t> hit(n);
            std::vector<double> range(n), end(3 * size_t(n));
            {
              py::gil_scoped_release release;
              f.castRays(origin, directions, max_range, max_continue, threads, hit.data(),
                         range.data(), end.data());
            }
            const py::ssize_t m = std::count(hit.begin(), hit.end(), uint8_t(1));
            py::array_t<int64_t> rays(m);
            py::array_t<double> ranges(m);
            py::array_t<double> ends({m, py::ssize_t(3)});
            int64_t* r = rays.mutable_data();
            double *g = ranges.mutable_data(), *e = ends.mutable_data();
            for (Eigen::Index i = 0; i < n; ++i) {
              if (!hit[i]) continue;
              *r++ = i, *g++ = range[i];
              for (int a = 0; a < 3; ++a) *e++ = end[3 * size_t(i) + a];
            }
            return py::make_tuple(rays, ranges, ends);
          },
          py::arg("origin"), py::arg("directions"), py::arg("max_range") = -1.0,
          py::arg("max_continue") = 3, py::arg("threads") = 0,
          "The rays from origin along the directions that end on the surface (SurfelField::\n"
          "castRays): (M,) int64 rows of those rays, ascending, their ranges and (M, 3) centres\n"
          "of the voxels they ended in; a LiDAR scan's misses are not copied out.");
}
