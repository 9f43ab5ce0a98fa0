// ess._core visibility: lists of sorted int64 target indices, one per position.
#include "ess/visibility.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "ess/occupancy_map.hpp"

namespace py = pybind11;

namespace {

py::list toArrays(std::vector<std::vector<int64_t>>&& sets) {
  py::list out;
  for (auto& s : sets) {
    py::array_t<int64_t> a(s.size());
    std::copy(s.begin(), s.end(), a.mutable_data());
    out.append(a);
  }
  return out;
}

ess::VisibilityParams params(double min_range, double max_range, double nadir_deg) {
  ess::VisibilityParams p;
  p.min_range = min_range;
  p.max_range = max_range;
  p.nadir_exclusion_deg = nadir_deg;
  return p;
}

}  // namespace

void define_visibility(py::module_& m) {
  m.def(
      "_visible_targets",
      [](const ess::DenseGrid& grid, const ess::PointsRef& positions, const ess::PointsRef& targets,
         double min_range, double max_range, double nadir_deg, const ess::OccupancyMap* reference,
         int threads) {
        std::vector<std::vector<int64_t>> sets;
        {
          py::gil_scoped_release release;
          sets = ess::visibleTargets(grid, positions, targets,
                                     params(min_range, max_range, nadir_deg), reference, threads);
        }
        return toArrays(std::move(sets));
      },
      py::arg("grid"), py::arg("positions"), py::arg("targets"), py::arg("min_range"),
      py::arg("max_range"), py::arg("nadir_deg") = 0.0, py::arg("reference") = nullptr,
      py::arg("threads") = 0);
  m.def(
      "_forward_visible_targets",
      [](const ess::DenseGrid& grid, const ess::PointsRef& positions, const ess::PointsRef& targets,
         const ess::PointsRef& directions, double min_range, double max_range, double nadir_deg,
         int threads) {
        std::vector<std::vector<int64_t>> sets;
        {
          py::gil_scoped_release release;
          sets = ess::forwardVisibleTargets(grid, positions, targets, directions,
                                            params(min_range, max_range, nadir_deg), threads);
        }
        return toArrays(std::move(sets));
      },
      py::arg("grid"), py::arg("positions"), py::arg("targets"), py::arg("directions"),
      py::arg("min_range"), py::arg("max_range"), py::arg("nadir_deg") = 0.0,
      py::arg("threads") = 0);
  m.def("_sphere_directions", &ess::sphereDirections, py::arg("h_step_deg"), py::arg("v_step_deg"),
        py::arg("v_max_deg"));
}
