# ESS: C++ core (ess_core), its pybind11 module (ess._core) and the GoogleTest suite.
cmake_minimum_required(VERSION 3.18)
# One version for everything: pyproject.toml's.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml ESS_VERSION_LINE REGEX "^version = ")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" ESS_VERSION ${ESS_VERSION_LINE})
project(ess VERSION ${ESS_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(ESS_BUILD_PYTHON "Build the ess._core Python module" ON)
option(ESS_BUILD_TESTS "Build the GoogleTest suite in tests/cpp" ON)

find_package(octomap REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# PCL's config looks for VTK (for its visualisation modules) even for these components;
# the core needs none of it, and VTK's MPI targets break configuring on Debian.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK ON)
find_package(PCL REQUIRED COMPONENTS common kdtree search registration)
find_package(OpenMP)

add_subdirectory(cpp)

if(ESS_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB ESS_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings/*.cpp)
  pybind11_add_module(_core MODULE ${ESS_BINDING_SOURCES})
  target_link_libraries(_core PRIVATE ess_core)
  target_compile_definitions(_core PRIVATE
    ESS_VERSION="${PROJECT_VERSION}"
    ESS_OCTOMAP_VERSION="${OCTOMAP_VERSION}"
    ESS_PCL_VERSION="${PCL_VERSION}")
  install(TARGETS _core LIBRARY DESTINATION ess)
  # The default configuration and the bundled sample halls travel with the package.
  install(DIRECTORY config/ DESTINATION ess/config)
endif()

if(ESS_BUILD_TESTS)
  find_package(GTest)
  if(GTest_FOUND)
    enable_testing()
    add_subdirectory(tests/cpp)
  else()
    message(WARNING "GoogleTest not found: tests/cpp is not built (apt-get install libgtest-dev)")
  endif()
endif()
