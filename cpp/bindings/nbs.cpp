// ess._core NBS: gains of candidates, the approximated static scan and the eraser.
#include "ess/nbs.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <optional>

#include "ess/occupancy_map.hpp"

namespace py = pybind11;

void define_nbs(py::module_& m) {
  m.def(
      "_gains",
      [](const ess::DenseGrid& grid, const ess::PointsRef& candidates,
         const ess::PointsRef& directions, double min_range, double max_range, double z_min,
         double z_max, int threads,
         std::optional<py::array_t<uint8_t, py::array::c_style | py::array::forcecast>> region,
         double region_resolution, std::array<double, 2> region_origin) {
        ess::PlaneMask mask;
        if (region) {
          if (region->ndim() != 2)
            throw std::invalid_argument("gain region: the mask must be 2-D (height, width)");
          mask.cells = region->data();
          mask.height = int(region->shape(0));
          mask.width = int(region->shape(1));
          mask.resolution = region_resolution;
          mask.origin_x = region_origin[0];
          mask.origin_y = region_origin[1];
        }
        std::vector<int64_t> g;
        {
          py::gil_scoped_release release;
          g = ess::gains(grid, candidates, directions, min_range, max_range, z_min, z_max, threads,
                         region ? &mask : nullptr);
        }
        py::array_t<int64_t> out(g.size());
        std::copy(g.begin(), g.end(), out.mutable_data());
        return out;
      },
      py::arg("grid"), py::arg("candidates"), py::arg("directions"), py::arg("min_range"),
      py::arg("max_range"), py::arg("z_min"), py::arg("z_max"), py::arg("threads") = 0,
      py::arg("region") = py::none(), py::arg("region_resolution") = 1.0,
      py::arg("region_origin") = std::array<double, 2>{0.0, 0.0},
      "Gain of each candidate (ess::gains). region: an optional (height, width) uint8 mask of\n"
      "the plane, cell (x, y) = region[y, x] with its lower corner at region_origin + (x, y) *\n"
      "region_resolution; a voxel counts only where the cell under its centre is set (beyond\n"
      "the mask: the nearest edge cell).");
  m.def(
      "_approximate_static",
      [](ess::OccupancyMap& static_map, const ess::DenseGrid& dynamic_grid,
         const ess::PointsRef& dynamic_occupied, const Eigen::Vector3d& position, double min_range,
         double max_range, double nadir_deg, int threads, ess::DenseGrid* static_grid) {
        ess::ApproxStats s;
        {
          py::gil_scoped_release release;
          s = ess::approximateStatic(static_map, dynamic_grid, dynamic_occupied, position,
                                     min_range, max_range, nadir_deg, threads, static_grid);
        }
        py::dict d;
        d["visible"] = s.visible;
        d["newly_occupied"] = s.newly_occupied;
        d["newly_free"] = s.newly_free;
        return d;
      },
      py::arg("static_map"), py::arg("dynamic_grid"), py::arg("dynamic_occupied"),
      py::arg("position"), py::arg("min_range"), py::arg("max_range"), py::arg("nadir_deg") = 0.0,
      py::arg("threads") = 0, py::arg("static_grid") = nullptr,
      "static_grid: None, or a DenseGrid.from_map of static_map as it is, brought up to date "
      "in place (equal to a fresh from_map with its padding).");
  m.def("_erase_along_rays", &ess::eraseAlongRays, py::arg("dynamic_map"), py::arg("origin"),
        py::arg("points"), py::arg("max_range") = -1.0, py::arg("threads") = 0,
        py::call_guard<py::gil_scoped_release>());
}
