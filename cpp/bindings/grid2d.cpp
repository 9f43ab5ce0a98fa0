// Bindings of Grid2D and the 2D ray geometry (raw names; python/ess/planning/grid2d.py wraps).
#include "ess/grid2d.hpp"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <stdexcept>
#include <string>

#include "ess/dense_grid.hpp"
#include "ess/occupancy_map.hpp"

namespace py = pybind11;
using ess::Cells;
using ess::CellsRef;
using ess::Grid2D;
using ess::RayOffsets;

namespace {

// Hands a vector to numpy without copying: the array owns it through a capsule.
template <class T>
py::array vectorToArray(std::vector<T>&& v, std::vector<py::ssize_t> shape,
                        py::dtype dtype = py::dtype::of<T>()) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule owner(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array(dtype, shape, owned->data(), owner);
}

std::vector<py::ssize_t> shapeOf(const Grid2D& g) { return {g.height(), g.width()}; }

Grid2D readAndProject(const std::string& path, double z_min, double z_max) {
  // OccupancyMap::read checks a corrupt or truncated file before OctoMap parses it.
  return Grid2D::fromOcTree(ess::OccupancyMap::read(path).tree(), z_min, z_max);
}

}  // namespace

void define_grid2d(py::module_& m) {
  using Release = py::call_guard<py::gil_scoped_release>;

  py::class_<RayOffsets>(m, "_RayOffsets")
      .def_property_readonly("offsets", [](const RayOffsets& r) { return r.offsets; })
      .def_property_readonly("starts",
                             [](const RayOffsets& r) {
                               return py::array_t<int64_t>(py::ssize_t(r.starts.size()),
                                                           r.starts.data());
                             })
      .def("__len__", &RayOffsets::numRays);

  m.def("_bresenham_line", &ess::bresenhamLine, py::arg("x0"), py::arg("y0"), py::arg("x1"),
        py::arg("y1"));
  m.def("_circle_points_angle", &ess::circlePointsAngle, py::arg("radius"), py::arg("step_deg"));
  m.def("_circle_points_bresenham", &ess::circlePointsBresenham, py::arg("radius"));
  m.def("_ray_offsets", &ess::rayOffsets, py::arg("endpoints"), Release());

  py::class_<Grid2D>(m, "_Grid2D")
      .def(py::init<int, int, double, double, double, uint8_t>(), py::arg("width"),
           py::arg("height"), py::arg("resolution"), py::arg("origin_x"), py::arg("origin_y"),
           py::arg("fill") = Grid2D::kUnknownCell)
      .def_static(
          "from_array",
          [](py::array_t<uint8_t, py::array::c_style | py::array::forcecast> a, double res,
             double ox, double oy) {
            if (a.ndim() != 2) throw std::invalid_argument("grid data must be 2-D (H, W)");
            Grid2D g(int(a.shape(1)), int(a.shape(0)), res, ox, oy);
            std::copy(a.data(), a.data() + a.size(), g.data());
            return g;
          },
          py::arg("data"), py::arg("resolution"), py::arg("origin_x"), py::arg("origin_y"))
      .def_static("from_octree_file", &readAndProject, py::arg("path"), py::arg("z_min"),
                  py::arg("z_max"), Release())
      .def_static(
          "from_map",
          [](const ess::OccupancyMap& map, double z_min, double z_max) {
            return Grid2D::fromOcTree(map.tree(), z_min, z_max);
          },
          py::arg("map"), py::arg("z_min"), py::arg("z_max"), Release())
      .def_static("from_dense", &Grid2D::fromDenseGrid, py::arg("grid"), py::arg("z_min"),
                  py::arg("z_max"), Release(),
                  "from_map's projection of a current DenseGrid snapshot of the map (equal cells, "
                  "origin and size), by an array pass.")
      .def_property_readonly("width", &Grid2D::width)
      .def_property_readonly("height", &Grid2D::height)
      .def_property_readonly("resolution", &Grid2D::resolution)
      .def_property_readonly(
          "origin", [](const Grid2D& g) { return py::make_tuple(g.originX(), g.originY()); })
      // A writable (H, W) view that keeps the grid alive.
      .def_property_readonly("data",
                             [](py::object self) {
                               Grid2D& g = self.cast<Grid2D&>();
                               return py::array_t<uint8_t>(shapeOf(g), g.data(), self);
                             })
      .def("count", &Grid2D::count, py::arg("value"))
      .def("copy", [](const Grid2D& g) { return Grid2D(g); })
      .def("inflated", &Grid2D::inflated, py::arg("radius"), py::arg("unknown_as_occupied") = false,
           Release())
      .def(
          "reachable",
          [](const Grid2D& g, int x, int y) {
            std::vector<uint8_t> mask;
            {
              py::gil_scoped_release release;
              mask = g.reachable(x, y);
            }
            return vectorToArray(std::move(mask), shapeOf(g), py::dtype("bool"));
          },
          py::arg("x"), py::arg("y"))
      .def(
          "distances_from",
          [](const Grid2D& g, int x, int y) {
            std::vector<double> dist;
            {
              py::gil_scoped_release release;
              dist = g.distancesFrom(x, y);
            }
            return vectorToArray(std::move(dist), shapeOf(g));
          },
          py::arg("x"), py::arg("y"))
      .def("shortest_path", &Grid2D::shortestPath, py::arg("sx"), py::arg("sy"), py::arg("gx"),
           py::arg("gy"), Release())
      .def("pairwise_distances", &Grid2D::pairwiseDistances, py::arg("cells"), Release())
      .def(
          "visited_cells",
          [](const Grid2D& g, int x, int y, const RayOffsets& rays, double min_range) {
            std::vector<int64_t> cells;
            {
              py::gil_scoped_release release;
              cells = g.visitedCells(x, y, rays, min_range);
            }
            const py::ssize_t n = py::ssize_t(cells.size());
            return vectorToArray(std::move(cells), {n});
          },
          py::arg("x"), py::arg("y"), py::arg("rays"), py::arg("min_range"))
      .def(
          "visited_cells_batch",
          [](const Grid2D& g, const CellsRef& positions, const RayOffsets& rays, double min_range) {
            std::vector<std::vector<int64_t>> sets;
            {
              py::gil_scoped_release release;
              sets = g.visitedCellsBatch(positions, rays, min_range);
            }
            py::list out;
            for (auto& s : sets) {
              const py::ssize_t n = py::ssize_t(s.size());
              out.append(vectorToArray(std::move(s), {n}));
            }
            return out;
          },
          py::arg("positions"), py::arg("rays"), py::arg("min_range"));
}
