// ess._core.OccupancyMap: numpy (N,3) float64 arrays in and out.
#include "ess/occupancy_map.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "ess/dense_grid.hpp"
#include "ray_outputs.hpp"

namespace py = pybind11;
using ess::OccupancyMap;

namespace {

py::array_t<int8_t> toArray(std::vector<int8_t>&& v) {
  auto* heap = new std::vector<int8_t>(std::move(v));
  py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<int8_t>*>(p); });
  return py::array_t<int8_t>({py::ssize_t(heap->size())}, {sizeof(int8_t)}, heap->data(), owner);
}

py::bytes mapBytes(const OccupancyMap& self) {
  std::string bytes;
  {
    py::gil_scoped_release release;
    bytes = self.toBytes();
  }
  return py::bytes(bytes);
}

}  // namespace

void define_occupancy_map(py::module_& m) {
  m.attr("UNKNOWN") = int(ess::kUnknown);
  m.attr("FREE") = int(ess::kFree);
  m.attr("OCCUPIED") = int(ess::kOccupied);

  py::class_<OccupancyMap>(m, "_OccupancyMap")
      .def(py::init<double>(), py::arg("resolution"))
      .def_static("read", &OccupancyMap::read, py::arg("path"),
                  py::call_guard<py::gil_scoped_release>())
      .def("write", &OccupancyMap::write, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("resolution", &OccupancyMap::resolution)
      .def("to_bytes", &mapBytes,
           "The whole map (sensor model and every node's log-odds) as bytes: from_bytes() of\n"
           "them goes on exactly as this map would (mission checkpoints).")
      .def_static(
          "from_bytes",
          [](const py::bytes& bytes) { return OccupancyMap::fromBytes(std::string(bytes)); },
          py::arg("data"), "The map to_bytes() wrote; RuntimeError on other bytes.")
      .def(py::pickle(
          &mapBytes,
          [](const py::bytes& bytes) { return OccupancyMap::fromBytes(std::string(bytes)); }))
      .def("num_leaf_nodes", &OccupancyMap::numLeafNodes)
      .def("insert_point_cloud", &OccupancyMap::insertPointCloud, py::arg("points"),
           py::arg("origin"), py::arg("max_range") = -1.0, py::arg("lazy_eval") = false,
           py::call_guard<py::gil_scoped_release>())
      .def(
          "insert_point_cloud_parallel",
          [](OccupancyMap& m, const ess::PointsRef& points, const Eigen::Vector3d& origin,
             double max_range, int threads, bool erase, bool changes) {
            std::vector<uint64_t> changed;
            ess::InsertStats s;
            {
              py::gil_scoped_release release;
              s = m.insertPointCloudParallel(points, origin, max_range, threads, erase,
                                             changes ? &changed : nullptr);
            }
            py::array_t<uint64_t> out(py::ssize_t(changed.size()));
            std::copy(changed.begin(), changed.end(), out.mutable_data());
            return py::make_tuple(s.dropped, s.erased, out);
          },
          py::arg("points"), py::arg("origin"), py::arg("max_range") = -1.0, py::arg("threads") = 0,
          py::arg("erase") = false, py::arg("changes") = false,
          "(dropped, erased, changes): changes (when asked for, else empty) are the voxels\n"
          "whose state changed, for DenseGrid.apply_changes.")
      .def("update_inner", &OccupancyMap::updateInner, py::arg("threads") = 0,
           py::call_guard<py::gil_scoped_release>(),
           "Brings the inner nodes up to date (each the largest log-odds of its children), as\n"
           "OctoMap's updateInnerOccupancy, over `threads` (0: all).")
      .def("set_occupied", &OccupancyMap::setOccupied, py::arg("points"),
           py::call_guard<py::gil_scoped_release>())
      .def("set_free", &OccupancyMap::setFree, py::arg("points"),
           py::call_guard<py::gil_scoped_release>())
      .def("set_occupied_keys", &OccupancyMap::setOccupiedKeys, py::arg("keys"),
           py::call_guard<py::gil_scoped_release>())
      .def(
          "states",
          [](const OccupancyMap& self, const ess::PointsRef& points) {
            std::vector<int8_t> s;
            {
              py::gil_scoped_release release;
              s = self.states(points);
            }
            return toArray(std::move(s));
          },
          py::arg("points"))
      .def("occupied_centers", &OccupancyMap::occupiedCenters,
           py::call_guard<py::gil_scoped_release>())
      .def("free_centers", &OccupancyMap::freeCenters, py::call_guard<py::gil_scoped_release>())
      .def("bounds", &OccupancyMap::bounds)
      .def(
          "cast_ray",
          [](const OccupancyMap& self, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
             double max_range, bool ignore_unknown) {
            Eigen::Vector3d end;
            const bool hit = self.castRay(origin, dir, max_range, ignore_unknown, end);
            return py::make_tuple(hit, end);
          },
          py::arg("origin"), py::arg("direction"), py::arg("max_range") = -1.0,
          py::arg("ignore_unknown") = false)
      .def(
          "cast_rays",
          [](const OccupancyMap& self, const ess::PointsRef& origins,
             const ess::PointsRef& directions, double max_range, bool ignore_unknown, int threads) {
            return castRaysInto(directions.rows(), [&](ess::DenseGrid::RayHits out) {
              ess::castRaysOcTree(self, origins, directions, max_range, ignore_unknown, threads,
                                  out);
            });
          },
          py::arg("origins"), py::arg("directions"), py::arg("max_range") = -1.0,
          py::arg("ignore_unknown") = false, py::arg("threads") = 0,
          "OctoMap's own castRay for many rays (the reference).")
      .def(
          "ray_keys",
          [](const OccupancyMap& self, const Eigen::Vector3d& origin, const Eigen::Vector3d& end) {
            octomap::KeyRay ray;
            const octomap::point3d o(float(origin.x()), float(origin.y()), float(origin.z()));
            const octomap::point3d e(float(end.x()), float(end.y()), float(end.z()));
            if (!self.tree().computeRayKeys(o, e, ray))
              throw std::out_of_range("ray end points outside the key range");
            ess::Keys keys(ray.size(), 3);
            Eigen::Index i = 0;
            for (const auto& k : ray) keys.row(i++) << k[0], k[1], k[2];
            return keys;
          },
          py::arg("origin"), py::arg("end"), "OctoMap's computeRayKeys (the reference).");
}
