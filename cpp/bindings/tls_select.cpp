// ess._core tls_select: the reverse TLS scan's candidate points (ess.sim.tls).
#include "ess/tls_select.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <utility>

namespace py = pybind11;

namespace {

// A vector handed to numpy without a copy: the array owns it through a capsule.
template <typename T>
py::array_t<T> toArray(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>({py::ssize_t(owned->size())}, {py::ssize_t(sizeof(T))}, owned->data(),
                        free_it);
}

template <typename Scalar>
py::tuple select(const ess::StridedPointsRef<Scalar>& points, const ess::StridedIndexRef& voxel,
                 const ess::IndexRef& visible, int64_t n_voxels, const Eigen::Vector3d& origin,
                 double min_range, double max_range, double v_min_deg, double v_max_deg,
                 double margin_deg, int threads) {
  ess::TlsWindow w;
  w.min_range = min_range;
  w.max_range = max_range;
  w.v_min_deg = v_min_deg;
  w.v_max_deg = v_max_deg;
  w.margin_deg = margin_deg;
  ess::TlsCandidates c;
  {
    py::gil_scoped_release release;
    c = ess::selectTlsCandidates<Scalar>(points, voxel, visible, n_voxels, origin, w, threads);
  }
  return py::make_tuple(toArray(std::move(c.index)), toArray(std::move(c.range)),
                        toArray(std::move(c.borderline)));
}

}  // namespace

void define_tls_select(py::module_& m) {
  const char* doc =
      "(index (M,) int64 ascending, r (M,) float64, borderline (B,) int64 positions in index):\n"
      "the points (N,3) float32 or float64 (any strides, read in place) whose voxel (N,) int32\n"
      "(-1: none) is among `visible` (indices < n_voxels), with min_range <= r <= max_range and\n"
      "v_min_deg <= elevation <= v_max_deg seen from origin, in numpy's arithmetic; points whose\n"
      "elevation lies within margin_deg of an edge are included and listed in borderline, for\n"
      "the caller to decide (asin is not correctly rounded). threads 0: all.";
  m.def("_tls_candidates", &select<float>, py::arg("points").noconvert(),
        py::arg("voxel").noconvert(), py::arg("visible"), py::arg("n_voxels"), py::arg("origin"),
        py::arg("min_range"), py::arg("max_range"), py::arg("v_min_deg"), py::arg("v_max_deg"),
        py::arg("margin_deg") = 1e-9, py::arg("threads") = 0, doc);
  m.def("_tls_candidates", &select<double>, py::arg("points").noconvert(),
        py::arg("voxel").noconvert(), py::arg("visible"), py::arg("n_voxels"), py::arg("origin"),
        py::arg("min_range"), py::arg("max_range"), py::arg("v_min_deg"), py::arg("v_max_deg"),
        py::arg("margin_deg") = 1e-9, py::arg("threads") = 0, doc);
}
