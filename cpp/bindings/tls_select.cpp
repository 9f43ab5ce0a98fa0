// ess._core tls_select: the reverse TLS scan's candidate points (ess.sim.tls).
#include "ess/tls_select.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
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

py::tuple thin(const ess::IndexRef& index, const ess::RangesRef& range,
               const ess::RangesRef& uniform, double a_h, double a_v, double density) {
  ess::TlsCandidates kept;
  {
    py::gil_scoped_release release;
    kept = ess::thinTlsCandidates(index, range, uniform, a_h, a_v, density);
  }
  return py::make_tuple(toArray(std::move(kept.index)), toArray(std::move(kept.range)));
}

template <typename Scalar>
py::tuple points(const ess::StridedPointsRef<Scalar>& reference,
                 const ess::StridedIndexRef& object_ids, const ess::IndexRef& index,
                 const ess::RangesRef& range, std::optional<ess::RangesRef> measured,
                 const Eigen::Vector3d& origin, double min_range, double max_range) {
  const py::ssize_t k = index.size();
  py::array_t<double> out({k, py::ssize_t(3)});
  py::array_t<int32_t> ids(k);
  int64_t n = 0;
  {
    double* o = out.mutable_data();
    int32_t* i = ids.mutable_data();
    py::gil_scoped_release release;
    n = ess::tlsPoints<Scalar>(reference, object_ids, index, range, measured ? &*measured : nullptr,
                               origin, min_range, max_range, o, i);
  }
  if (n == k) return py::make_tuple(out, ids);
  return py::make_tuple(out[py::slice(0, n, 1)], ids[py::slice(0, n, 1)]);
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
  m.def("_tls_thin", &thin, py::arg("index"), py::arg("range"), py::arg("uniform"), py::arg("a_h"),
        py::arg("a_v"), py::arg("reference_density"),
        "(index, range) of the candidates kept by the reverse TLS thinning: uniform[k] <\n"
        "1 / ((r² a_h) a_v) / reference_density, in numpy's order of operations.");
  const char* points_doc =
      "(points (K,3) float64, object ids (K,) int32) of the kept candidates (index, range) of\n"
      "the reference (points, object_ids; any strides): o + (d / r) * measured where the\n"
      "measured range is in [min_range, max_range], or o + d when measured is None.";
  m.def("_tls_points", &points<float>, py::arg("reference").noconvert(),
        py::arg("object_ids").noconvert(), py::arg("index"), py::arg("range"), py::arg("measured"),
        py::arg("origin"), py::arg("min_range"), py::arg("max_range"), points_doc);
  m.def("_tls_points", &points<double>, py::arg("reference").noconvert(),
        py::arg("object_ids").noconvert(), py::arg("index"), py::arg("range"), py::arg("measured"),
        py::arg("origin"), py::arg("min_range"), py::arg("max_range"), points_doc);
}
