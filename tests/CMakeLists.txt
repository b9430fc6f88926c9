find_package(GTest REQUIRED)
include(GoogleTest)

# One executable per test file; each is discovered by ctest test by test. Parameterized tests
# name their instances (INSTANTIATE_TEST_SUITE_P's name generator): NO_PRETTY_VALUES keeps
# those names as they are instead of appending the printed parameter.
function(backstep_add_test name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE backstep::backstep ${ARG_LIBS} backstep_warnings GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 NO_PRETTY_VALUES)
endfunction()

backstep_add_test(test_dual)
backstep_add_test(test_argument_checks)
backstep_add_test(test_dual_edges)
backstep_add_test(test_reference)
backstep_add_test(test_lyapunov_identity)
backstep_add_test(test_projection_damping)
backstep_add_test(test_small_cholesky)
backstep_add_test(test_evaluate_contract)
backstep_add_test(test_closed_loop_example)
if(TARGET backstep_sim)
  backstep_add_test(test_cvode_integrator LIBS backstep::sim)
  backstep_add_test(test_arkode_integrator LIBS backstep::sim)
  backstep_add_test(test_metrics)
  backstep_add_test(test_sampled_loop LIBS backstep::sim)
  backstep_add_test(test_modular_design LIBS backstep::sim)
  backstep_add_test(test_measured_outputs)
endif()
backstep_add_test(test_ehss)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC's -Wfree-nonheap-object misfires on the destructor of AnyReference's std::variant once
  # the whole test body is inlined (one of the false positives of GCC meta-bug 99098); ASan,
  # LeakSanitizer and valgrind run this test clean.
  target_compile_options(test_ehss PRIVATE -Wno-free-nonheap-object)
endif()
if(TARGET backstep_ehss_simulation)
  backstep_add_test(test_ehss_simulation LIBS backstep::ehss_simulation)
  backstep_add_test(test_ehss_units LIBS backstep::ehss_simulation)
  backstep_add_test(test_ehss_study LIBS backstep::ehss_simulation)
  backstep_add_test(test_ehss_integrators LIBS backstep::ehss_simulation)
  backstep_add_test(test_ehss_options LIBS backstep::ehss_simulation)
  backstep_add_test(test_ehss_scenario_schema LIBS backstep::ehss_simulation)
  backstep_add_test(test_ehss_scenario_file LIBS backstep::ehss_simulation)
  target_compile_definitions(test_ehss_scenario_file PRIVATE
    BACKSTEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
if(TARGET ehss_sim)
  backstep_add_test(test_ehss_sim_cli)
  target_compile_definitions(test_ehss_sim_cli PRIVATE EHSS_SIM_PATH="$<TARGET_FILE:ehss_sim>")
  add_dependencies(test_ehss_sim_cli ehss_sim)
endif()

# Generated closed-form controllers of the test plants, against the dual path.
backstep_add_test(test_codegen_expression)
backstep_add_test(test_generated_controller)
set(test_plants ${CMAKE_CURRENT_SOURCE_DIR}/test_plants.hpp)
foreach(order 2 3 4 5 6)
  backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
    CLASS "backstep::test::ParametricChain<${order}>" NAME Chain${order}Law)
endforeach()
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS "backstep::test::ParametricChain<4>" NAME Chain4FullGammaLaw GAMMA full)
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS backstep::test::ThesisExample NAME ThesisExampleLaw GAMMA full)
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS backstep::test::EhssShaped NAME EhssShapedLaw GAMMA full)
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS backstep::test::FourthOrderUnknown NAME FourthOrderUnknownLaw GAMMA full)
# With the generic controller's options: damping and projection (diagonal Γ: Θ and ϱ bounds;
# full Γ: ϱ bounds), and the modular design's law (damping, no adaptation).
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS backstep::test::EhssShaped NAME EhssShapedOptionsLaw DAMPING PROJECTION)
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS backstep::test::FourthOrderUnknown NAME FourthOrderUnknownOptionsLaw GAMMA full DAMPING PROJECTION)
backstep_generate_controller(TARGET test_generated_controller PLANT ${test_plants}
  CLASS "backstep::test::ParametricChain<4>" NAME Chain4ModularLaw DAMPING NO_ADAPTATION)
backstep_generate_controller(TARGET test_generated_controller
  PLANT ${CMAKE_CURRENT_SOURCE_DIR}/guarded_plant.hpp CLASS backstep::test::GuardedPlant
  NAME GuardedPlantLaw)
# The chain's n = 7 and 8 in an executable of their own: the dual reference at n = 8 needs a
# large stack (a thread of its own) and the generated laws are the longest to compile.
backstep_add_test(test_generated_chain_long)
find_package(Threads REQUIRED)
target_link_libraries(test_generated_chain_long PRIVATE Threads::Threads)
foreach(order 7 8)
  backstep_generate_controller(TARGET test_generated_chain_long PLANT ${test_plants}
    CLASS "backstep::test::ParametricChain<${order}>" NAME Chain${order}Law)
endforeach()

# Plant descriptions the library must reject at compile time: the same source compiles with a
# valid coefficient_sign and fails, with the static_assert's message, with {0, 2}.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  get_target_property(backstep_eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  set(backstep_syntax_check ${CMAKE_CXX_COMPILER} -std=c++17 -fsyntax-only
      -I${PROJECT_SOURCE_DIR}/include)
  foreach(dir ${backstep_eigen_include})
    list(APPEND backstep_syntax_check -isystem ${dir})
  endforeach()
  set(source ${CMAKE_CURRENT_SOURCE_DIR}/compile_fail_coefficient_sign.cpp)
  add_test(NAME CompileFail.CoefficientSignOutsideMinusOneToOneIsRejected
           COMMAND ${backstep_syntax_check} -DBACKSTEP_TEST_SIGN=2 ${source})
  set_tests_properties(CompileFail.CoefficientSignOutsideMinusOneToOneIsRejected PROPERTIES
    PASS_REGULAR_EXPRESSION "coefficient_sign entries must be -1, 0 or \\+1")
  add_test(NAME CompileFail.CoefficientSignControlCompiles
           COMMAND ${backstep_syntax_check} -DBACKSTEP_TEST_SIGN=1 ${source})
endif()

# Separate projects consume the installed package (find_package(backstep CONFIG)): the core
# without SUNDIALS, the sim component, and a cross build (consumer/run_consumer_test.cmake).
# With the FMUs, the consumer's controller FMU runs in FMPy too (the interpreter CMake found FMPy in).
set(consumer_python "")
if(BACKSTEP_BUILD_FMUS)
  set(consumer_python ${Python_EXECUTABLE})
endif()
add_test(NAME InstalledPackage.ConsumerProjectBuildsAndRuns
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DPYTHON=${consumer_python}
                 -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)

# The layering of include/backstep (docs/architecture.md): no header includes a layer above its
# own; and the check itself refuses a generic header that names the application.
add_test(NAME Architecture.NoHeaderIncludesALayerAboveItsOwn
         COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
set_tests_properties(Architecture.NoHeaderIncludesALayerAboveItsOwn PROPERTIES
  PASS_REGULAR_EXPRESSION "every one within its layer")
add_test(NAME Architecture.TheLayerCheckRefusesAGenericHeaderNamingTheApplication
         COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/fixtures/climbing_include
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
set_tests_properties(Architecture.TheLayerCheckRefusesAGenericHeaderNamingTheApplication PROPERTIES
  PASS_REGULAR_EXPRESSION "sim/climbs.hpp \\(sim\\): includes backstep/ehss/model.hpp \\(ehss\\)")
