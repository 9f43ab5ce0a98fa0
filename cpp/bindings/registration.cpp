// ess._core registration: per-object ICP of reference points into the gathered cloud.
#include "ess/registration.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

namespace py = pybind11;

void define_registration(py::module_& m) {
  const ess::AlignParams defaults;
  m.def(
      "align_objects",
      [](const ess::PointsFRef& source, const std::vector<int64_t>& offsets,
         const ess::PointsRef& origins, const ess::PointsFRef& target, double crop_margin_m,
         const std::vector<double>& schedule_m, int max_iterations, double transformation_epsilon,
         int64_t min_target_points, int64_t max_target_points, int64_t max_source_points,
         double inlier_m, int threads) {
        ess::AlignParams p;
        p.crop_margin_m = crop_margin_m;
        p.correspondence_schedule_m = schedule_m;
        p.max_iterations = max_iterations;
        p.transformation_epsilon = transformation_epsilon;
        p.min_target_points = min_target_points;
        p.max_target_points = max_target_points;
        p.max_source_points = max_source_points;
        p.inlier_m = inlier_m;
        p.threads = threads;
        ess::AlignResult r;
        {
          py::gil_scoped_release release;
          r = ess::alignObjects(source, offsets, origins, target, p);
        }
        const py::ssize_t k = py::ssize_t(r.transforms.size());
        py::array_t<double> transforms({k, py::ssize_t(4), py::ssize_t(4)});
        py::array_t<double> fitness(k);
        py::array_t<int64_t> target_points(k);
        py::array_t<int64_t> inliers(k);
        py::array_t<bool> converged(k);
        for (py::ssize_t i = 0; i < k; ++i) {
          // Eigen is column-major; numpy's (4,4) rows are the matrix rows.
          Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(transforms.mutable_data(i)) =
              r.transforms[i];
          fitness.mutable_at(i) = r.fitness[i];
          target_points.mutable_at(i) = r.target_points[i];
          inliers.mutable_at(i) = r.inliers[i];
          converged.mutable_at(i) = r.converged[i];
        }
        py::dict d;
        d["transforms"] = transforms;
        d["fitness"] = fitness;
        d["target_points"] = target_points;
        d["inliers"] = inliers;
        d["converged"] = converged;
        return d;
      },
      py::arg("source").noconvert(), py::arg("offsets"), py::arg("origins"),
      py::arg("target").noconvert(), py::arg("crop_margin_m") = defaults.crop_margin_m,
      py::arg("schedule_m") = defaults.correspondence_schedule_m,
      py::arg("max_iterations") = defaults.max_iterations,
      py::arg("transformation_epsilon") = defaults.transformation_epsilon,
      py::arg("min_target_points") = defaults.min_target_points,
      py::arg("max_target_points") = defaults.max_target_points,
      py::arg("max_source_points") = defaults.max_source_points,
      py::arg("inlier_m") = defaults.inlier_m, py::arg("threads") = 0,
      "Per-object ICP (PCL IterativeClosestPoint) of reference points into a gathered cloud.\n"
      "source (N,3) float32: all objects' points, grouped; offsets (K+1) int64: object k owns\n"
      "source[offsets[k]:offsets[k+1]]; origins (K,3) float64: each object's pivot; target\n"
      "(M,3) float32 (M < 2^32 - 1; non-finite points ignored). source and target must be\n"
      "C-contiguous float32 (read in place). Each object's crop is the box of its points grown\n"
      "by crop_margin_m; ICP runs one stage per correspondence distance in schedule_m (coarse\n"
      "to fine, max_iterations each). A crop with more than max_target_points (an object with\n"
      "more than max_source_points) is thinned by a random sample seeded with the object's\n"
      "index (reproducible on any thread count); a crop with fewer than\n"
      "min_target_points, or an empty source, is not aligned.\n"
      "Returns dict: transforms (K,4,4) float64 about each origin o (p -> R (p - o) + o + t;\n"
      "identity when not aligned), fitness (K,) mean squared distance within the last stage's\n"
      "distance (NaN when not aligned), target_points (K,) int64 crop sizes before thinning,\n"
      "inliers (K,) int64: the object's source points (all of them) with a point of its\n"
      "(thinned) crop within inlier_m once aligned, 0 when not aligned; converged (K,) bool.\n"
      "Raises ValueError on malformed offsets or bad parameters.");
}
