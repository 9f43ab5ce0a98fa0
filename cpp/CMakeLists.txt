# ess_core: every public header in include/ess, every source in src.
file(GLOB ESS_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ess_core STATIC ${ESS_CORE_SOURCES})
target_include_directories(ess_core PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${OCTOMAP_INCLUDE_DIRS}
  ${PCL_INCLUDE_DIRS})
target_link_libraries(ess_core PUBLIC ${OCTOMAP_LIBRARIES} Eigen3::Eigen ${PCL_LIBRARIES})
if(OpenMP_CXX_FOUND)
  target_link_libraries(ess_core PUBLIC OpenMP::OpenMP_CXX)
endif()
target_compile_options(ess_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
# The reverse TLS selection and the LiDAR's turns must compute numpy's values bit for bit: no
# fused multiply-add.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/tls_select.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/lidar_geometry.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
