# Every tests/cpp/test_*.cpp is one GoogleTest binary, registered with ctest.
include(GoogleTest)
file(GLOB ESS_CPP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
# Real maps live beside the checkout (../shared/data); tests skip when they are absent.
get_filename_component(ESS_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data ABSOLUTE)
foreach(test_source ${ESS_CPP_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  add_executable(${test_name} ${test_source})
  target_link_libraries(${test_name} PRIVATE ess_core GTest::gtest GTest::gtest_main)
  target_compile_definitions(${test_name} PRIVATE ESS_DATA_DIR="${ESS_DATA_DIR}")
  gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60)
endforeach()
