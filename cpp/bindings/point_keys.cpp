// ess._core point_keys: packed OctoMap keys of many points (ess.keys.pack_point_keys).
#include "ess/point_keys.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace {

template <typename Scalar>
py::array_t<int64_t> pack(const ess::StridedPointsRef<Scalar>& points, double resolution,
                          int threads) {
  py::array_t<int64_t> out(points.rows());
  int64_t* data = out.mutable_data();
  {
    py::gil_scoped_release release;
    ess::packPointKeys<Scalar>(points, resolution, data, threads);
  }
  return out;
}

}  // namespace

void define_point_keys(py::module_& m) {
  const char* doc =
      "(N,) int64: pack_keys(coord_to_key(points, resolution)) of points (N,3) float32 or\n"
      "float64 (any strides, read in place), in one pass; unchecked like coord_to_key.";
  m.def("_pack_point_keys", &pack<float>, py::arg("points").noconvert(), py::arg("resolution"),
        py::arg("threads") = 0, doc);
  m.def("_pack_point_keys", &pack<double>, py::arg("points").noconvert(), py::arg("resolution"),
        py::arg("threads") = 0, doc);
}
