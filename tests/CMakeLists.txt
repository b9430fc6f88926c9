find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per test file; each is discovered by ctest test by test.
function(backstep_add_test name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE backstep::backstep ${ARG_LIBS} backstep_warnings GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

backstep_add_test(test_dual)
backstep_add_test(test_reference)
backstep_add_test(test_lyapunov_identity)
backstep_add_test(test_closed_loop_example)
if(TARGET backstep_sim)
  backstep_add_test(test_cvode_integrator LIBS backstep::sim)
endif()
