// Bindings of the LiDAR's turns about the vertical axis.
#include "ess/yaw_frames.hpp"

#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

namespace py = pybind11;

void define_yaw_frames(py::module_& m) {
  m.def("_rotate_yaw", &ess::rotateYaw, py::arg("v"), py::arg("c"), py::arg("s"),
        py::call_guard<py::gil_scoped_release>(),
        "(N, 3) rows turned about z by the angle of cosine c and sine s:\n"
        "(c·x − s·y, s·x + c·y, z), numpy's arithmetic bit for bit.");
  m.def("_reframe", &ess::reframe, py::arg("points"), py::arg("origin"), py::arg("c1"),
        py::arg("s1"), py::arg("c2"), py::arg("s2"), py::arg("new_origin"),
        py::call_guard<py::gil_scoped_release>(),
        "_rotate_yaw(_rotate_yaw(points − origin, c1, s1), c2, s2) + new_origin, in one\n"
        "pass, numpy's arithmetic bit for bit.");
}
