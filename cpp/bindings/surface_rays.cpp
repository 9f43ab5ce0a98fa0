// ess._core._SurfelField: rays that end on the surface inside their voxel.
#include "ess/surface_rays.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace py = pybind11;

void define_surface_rays(py::module_& m) {
  py::class_<ess::SurfelField>(m, "_SurfelField")
      .def(py::init<const ess::DenseGrid&, const ess::PointsRef&, const ess::PointsRef&,
                    const ess::PointsRef&>(),
           py::arg("grid"), py::arg("centres"), py::arg("centroids"), py::arg("normals"),
           py::keep_alive<1, 2>())  // the field reads the grid
      .def(
          "cast_rays",
          [](const ess::SurfelField& f, const Eigen::Vector3d& origin,
             const ess::PointsRef& directions, double max_range, int max_continue, int threads) {
            const py::ssize_t n = directions.rows();
            py::array_t<bool> hit(n);
            py::array_t<double> range(n);
            py::array_t<double> end({n, py::ssize_t(3)});
            {
              py::gil_scoped_release release;
              f.castRays(origin, directions, max_range, max_continue, threads,
                         reinterpret_cast<uint8_t*>(hit.mutable_data()), range.mutable_data(),
                         end.mutable_data());
            }
            return py::make_tuple(hit, range, end);
          },
          py::arg("origin"), py::arg("directions"), py::arg("max_range") = -1.0,
          py::arg("max_continue") = 3, py::arg("threads") = 0);
}
