// Bindings of the simulated LiDAR's point arithmetic.
#include "ess/lidar_geometry.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <optional>
#include <stdexcept>
#include <vector>

namespace py = pybind11;

using Rows = py::array_t<int64_t, py::array::c_style | py::array::forcecast>;
using Ranges = py::array_t<double, py::array::c_style | py::array::forcecast>;

void define_lidar_geometry(py::module_& m) {
  m.def("_rotate_yaw", &ess::rotateYaw, py::arg("v"), py::arg("c"), py::arg("s"),
        py::call_guard<py::gil_scoped_release>(),
        "(N, 3) rows turned about z by the angle of cosine c and sine s:\n"
        "(c·x − s·y, s·x + c·y, z), numpy's arithmetic bit for bit.");
  m.def("_reframe", &ess::reframe, py::arg("points"), py::arg("origin"), py::arg("c1"),
        py::arg("s1"), py::arg("c2"), py::arg("s2"), py::arg("new_origin"),
        py::call_guard<py::gil_scoped_release>(),
        "_rotate_yaw(_rotate_yaw(points − origin, c1, s1), c2, s2) + new_origin, in one\n"
        "pass, numpy's arithmetic bit for bit.");
  m.def(
      "_ray_points",
      [](const Eigen::Vector3d& origin, const ess::PointsRef& directions, std::optional<Rows> rows,
         const Ranges& ranges, double min_range, double max_range) {
        const size_t n = size_t(ranges.size());
        const int64_t* r = nullptr;
        if (rows) {
          if (size_t(rows->size()) != n)
            throw std::invalid_argument("_ray_points: rows and ranges differ in length");
          r = rows->data();
          for (size_t i = 0; i < n; ++i)
            if (r[i] < 0 || r[i] >= directions.rows())
              throw std::out_of_range("_ray_points: a row outside the directions");
        } else if (Eigen::Index(n) != directions.rows()) {
          throw std::invalid_argument("_ray_points: directions and ranges differ in length");
        }
        std::vector<uint8_t> keep;
        ess::Points points;
        {
          py::gil_scoped_release release;
          points =
              ess::rayPoints(origin, directions, r, ranges.data(), n, min_range, max_range, keep);
        }
        const py::ssize_t count = py::ssize_t(n);
        py::array_t<bool> mask(count);
        std::copy(keep.begin(), keep.end(), reinterpret_cast<uint8_t*>(mask.mutable_data()));
        return py::make_tuple(points, mask);
      },
      py::arg("origin"), py::arg("directions"), py::arg("rows"), py::arg("ranges"),
      py::arg("min_range"), py::arg("max_range"),
      "(origin + directions[rows] * ranges[:, None] where min_range <= ranges <= max_range,\n"
      "that mask): numpy's arithmetic bit for bit, without the copies. rows None: row i.");
}
