// ess._core nearest: distances from query points to their nearest cloud point.
#include "ess/nearest.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <limits>

namespace py = pybind11;

void define_nearest(py::module_& m) {
  m.def(
      "nearest_distances",
      [](const ess::PointsFRef& queries, const ess::PointsFRef& cloud, int threads,
         float max_distance) {
        py::array_t<float> out(queries.rows());
        float* data = out.mutable_data();
        {
          py::gil_scoped_release release;
          ess::nearestDistances(queries, cloud, data, threads, max_distance);
        }
        return out;
      },
      py::arg("queries").noconvert(), py::arg("cloud").noconvert(), py::arg("threads") = 0,
      py::arg("max_distance") = std::numeric_limits<float>::infinity(),
      "(N,) float32: for each query (N,3) float32 the Euclidean distance to the nearest finite\n"
      "point of cloud (M,3) float32, by an exact PCL k-d tree (KdTreeFLANN) built once over the\n"
      "cloud; queries run on `threads` threads (0: all). Both arrays must be C-contiguous\n"
      "float32 (they are read in place, never copied). An empty cloud gives +inf, a non-finite\n"
      "query NaN; non-finite cloud points are skipped. max_distance (> 0, else ValueError): a\n"
      "query with no point this close gets +inf, and the search stays within that radius\n"
      "(far queries are then cheap: use it when farther is all the same). The tree needs ~40 B per "
      "cloud point,\n"
      "the query order 4 B per query; at most 2^32 - 2 queries (else ValueError).");
}
