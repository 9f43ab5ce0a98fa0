#pragma once
// Numpy outputs for batched ray casts: allocated with the GIL held, filled without it.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "ess/dense_grid.hpp"

template <class Cast>
pybind11::tuple castRaysInto(Eigen::Index n, Cast cast) {
  namespace py = pybind11;
  py::array_t<bool> hit(n);
  py::array_t<double> end({py::ssize_t(n), py::ssize_t(3)});
  ess::DenseGrid::RayHits out{reinterpret_cast<uint8_t*>(hit.mutable_data()), end.mutable_data()};
  {
    py::gil_scoped_release release;
    cast(out);
  }
  return py::make_tuple(hit, end);
}
