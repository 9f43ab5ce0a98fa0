// The one Python module ess._core: each topic adds itself through its define_<topic>().
#include <pybind11/pybind11.h>

namespace py = pybind11;

void define_occupancy_map(py::module_& m);
void define_dense_grid(py::module_& m);
void define_grid2d(py::module_& m);
void define_voxelize(py::module_& m);
void define_visibility(py::module_& m);
void define_nbs(py::module_& m);
void define_surface_rays(py::module_& m);
void define_nearest(py::module_& m);
void define_registration(py::module_& m);
void define_downsample(py::module_& m);
void define_tls_select(py::module_& m);
void define_point_keys(py::module_& m);
void define_lidar_geometry(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "ESS C++ core (OctoMap, PCL, Eigen)";
  m.attr("__version__") = ESS_VERSION;
  m.attr("octomap_version") = ESS_OCTOMAP_VERSION;
  m.attr("pcl_version") = ESS_PCL_VERSION;
  define_occupancy_map(m);
  define_dense_grid(m);
  define_grid2d(m);
  define_voxelize(m);
  define_visibility(m);
  define_nbs(m);
  define_surface_rays(m);
  define_nearest(m);
  define_registration(m);
  define_downsample(m);
  define_tls_select(m);
  define_point_keys(m);
  define_lidar_geometry(m);
}
