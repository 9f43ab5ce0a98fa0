// ess._core NBS: gains of candidates, the approximated static scan and the eraser.
#include "ess/nbs.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "ess/occupancy_map.hpp"

namespace py = pybind11;

void define_nbs(py::module_& m) {
  m.def(
      "_gains",
      [](const ess::DenseGrid& grid, const ess::PointsRef& candidates,
         const ess::PointsRef& directions, double min_range, double max_range, double z_min,
         double z_max, int threads) {
        std::vector<int64_t> g;
        {
          py::gil_scoped_release release;
          g = ess::gains(grid, candidates, directions, min_range, max_range, z_min, z_max, threads);
        }
        py::array_t<int64_t> out(g.size());
        std::copy(g.begin(), g.end(), out.mutable_data());
        return out;
      },
      py::arg("grid"), py::arg("candidates"), py::arg("directions"), py::arg("min_range"),
      py::arg("max_range"), py::arg("z_min"), py::arg("z_max"), py::arg("threads") = 0);
  m.def(
      "_approximate_static",
      [](ess::OccupancyMap& static_map, const ess::DenseGrid& dynamic_grid,
         const ess::PointsRef& dynamic_occupied, const Eigen::Vector3d& position, double min_range,
         double max_range, double nadir_deg, int threads) {
        ess::ApproxStats s;
        {
          py::gil_scoped_release release;
          s = ess::approximateStatic(static_map, dynamic_grid, dynamic_occupied, position,
                                     min_range, max_range, nadir_deg, threads);
        }
        py::dict d;
        d["visible"] = s.visible;
        d["newly_occupied"] = s.newly_occupied;
        d["newly_free"] = s.newly_free;
        return d;
      },
      py::arg("static_map"), py::arg("dynamic_grid"), py::arg("dynamic_occupied"),
      py::arg("position"), py::arg("min_range"), py::arg("max_range"), py::arg("nadir_deg") = 0.0,
      py::arg("threads") = 0);
  m.def("_erase_along_rays", &ess::eraseAlongRays, py::arg("dynamic_map"), py::arg("origin"),
        py::arg("points"), py::arg("max_range") = -1.0, py::arg("threads") = 0,
        py::call_guard<py::gil_scoped_release>());
}
