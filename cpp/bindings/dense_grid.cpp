// ess._core.DenseGrid: the flat snapshot and its fast traversal.
#include "ess/dense_grid.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "ess/occupancy_map.hpp"
#include "ray_outputs.hpp"

namespace py = pybind11;
using ess::DenseGrid;

namespace {

std::array<int, 3> keyArray(const octomap::OcTreeKey& k) {
  return {int(k[0]), int(k[1]), int(k[2])};
}

octomap::point3d toPoint(const Eigen::Vector3d& v) {
  return octomap::point3d(float(v.x()), float(v.y()), float(v.z()));
}

}  // namespace

void define_dense_grid(py::module_& m) {
  py::class_<DenseGrid>(m, "_DenseGrid")
      .def_static("from_map", &DenseGrid::fromMap, py::arg("map"), py::arg("padding") = 1,
                  py::arg("clearance") = true, py::call_guard<py::gil_scoped_release>(),
                  "Snapshot over the map's known box grown by padding; clearance False: no "
                  "clearance fields (states only, castRay voxel by voxel), half the time.")
      .def("update", &DenseGrid::update, py::arg("map"), py::arg("clearance") = true,
           py::call_guard<py::gil_scoped_release>())
      .def(
          "apply_changes",
          [](DenseGrid& g, const py::array_t<uint64_t, py::array::c_style>& changes) {
            if (changes.ndim() != 1) throw std::invalid_argument("changes must be 1-D");
            const std::vector<uint64_t> c(changes.data(), changes.data() + changes.size());
            py::gil_scoped_release release;
            g.applyChanges(c);
          },
          py::arg("changes"),
          "The state changes of one insert_point_cloud_parallel(changes=True) of the map this\n"
          "grid is a from_map snapshot of: it then equals a from_map of the map after it, box\n"
          "included. Clearance fields are stale afterwards (refresh_clearance).")
      .def("refresh_clearance", &DenseGrid::refreshClearance,
           py::call_guard<py::gil_scoped_release>(),
           "Computes the clearance fields again (castRay's jumps), as from_map makes them.")
      .def_property_readonly("has_clearance", &DenseGrid::hasClearance)
      .def_property_readonly("resolution", &DenseGrid::resolution)
      .def_property_readonly("min_key", [](const DenseGrid& g) { return keyArray(g.minKey()); })
      .def_property_readonly("dims", &DenseGrid::dims)
      .def("count", &DenseGrid::count, py::arg("state"))
      .def("array",
           [](py::object self) {
             // A read-only (nx, ny, nz) view that keeps the grid alive; x varies fastest.
             const auto& g = self.cast<const DenseGrid&>();
             const auto d = g.dims();
             py::array_t<int8_t> a({d[0], d[1], d[2]},
                                   {py::ssize_t(1), py::ssize_t(d[0]), py::ssize_t(d[0]) * d[1]},
                                   g.data().data(), self);
             a.attr("setflags")(false);
             return a;
           })
      .def("centers", &DenseGrid::centers, py::arg("state"),
           py::call_guard<py::gil_scoped_release>(),
           "(N, 3) centres of the voxels in `state`, x fastest, then y, then z (float32 "
           "coordinates as OctoMap's keyToCoord gives them, held as float64).")
      .def(
          "states",
          [](const DenseGrid& g, const ess::PointsRef& points) {
            const auto s = g.states(points);
            py::array_t<int8_t> a(s.size());
            std::copy(s.begin(), s.end(), a.mutable_data());
            return a;
          },
          py::arg("points"))
      .def(
          "cast_ray",
          [](const DenseGrid& g, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
             double max_range, bool ignore_unknown) {
            octomap::point3d end;
            const bool hit =
                g.castRay(toPoint(origin), toPoint(dir), end, ignore_unknown, max_range);
            return py::make_tuple(hit, Eigen::Vector3d(end.x(), end.y(), end.z()));
          },
          py::arg("origin"), py::arg("direction"), py::arg("max_range") = -1.0,
          py::arg("ignore_unknown") = false)
      .def(
          "cast_rays",
          [](const DenseGrid& g, const ess::PointsRef& origins, const ess::PointsRef& directions,
             double max_range, bool ignore_unknown, int threads) {
            return castRaysInto(directions.rows(), [&](ess::DenseGrid::RayHits out) {
              g.castRays(origins, directions, max_range, ignore_unknown, threads, out);
            });
          },
          py::arg("origins"), py::arg("directions"), py::arg("max_range") = -1.0,
          py::arg("ignore_unknown") = false, py::arg("threads") = 0)
      .def(
          "ray_keys",
          [](const DenseGrid& g, const Eigen::Vector3d& origin, const Eigen::Vector3d& end) {
            octomap::KeyRay ray;
            if (!g.computeRayKeys(toPoint(origin), toPoint(end), ray))
              throw std::out_of_range("ray end points outside the key range");
            ess::Keys keys(ray.size(), 3);
            Eigen::Index i = 0;
            for (const auto& k : ray) keys.row(i++) << k[0], k[1], k[2];
            return keys;
          },
          py::arg("origin"), py::arg("end"),
          "Keys of the voxels from origin up to (not including) end's voxel.");
}
