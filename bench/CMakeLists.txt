# backstep_bench: Google Benchmark microbenchmarks of the controller paths and the simulation,
# against a CasADi-generated peer when CasADi is importable by python3 (generated at build time).
find_package(benchmark CONFIG QUIET)
if(NOT benchmark_FOUND)
  message(STATUS "backstep: Google Benchmark not found, backstep_bench disabled "
                 "(apt-get install libbenchmark-dev)")
  return()
endif()
if(NOT TARGET backstep_ehss_simulation)
  message(STATUS "backstep: backstep_bench needs SUNDIALS (backstep::sim), disabled")
  return()
endif()

# ---- the CasADi peer: detected at configure time, generated at build time ----
set(backstep_have_casadi_peer 0)
find_program(BACKSTEP_PYTHON3 NAMES python3)
if(BACKSTEP_PYTHON3)
  # Resolve shims (pyenv) to the interpreter that imported casadi, so the build runs that one.
  execute_process(
    COMMAND "${BACKSTEP_PYTHON3}" -c "import sys, casadi; print(sys.executable, end='')"
    RESULT_VARIABLE casadi_import_result
    OUTPUT_VARIABLE casadi_python
    ERROR_QUIET)
  if(casadi_import_result EQUAL 0)
    set(backstep_have_casadi_peer 1)
  endif()
endif()

if(backstep_have_casadi_peer)
  enable_language(C)
  set(peer_dir ${CMAKE_CURRENT_BINARY_DIR}/casadi_peer)
  set(peer_generator ${CMAKE_CURRENT_SOURCE_DIR}/peer/generate_casadi_peer.py)
  add_custom_command(
    OUTPUT ${peer_dir}/ehss_casadi_peer.c ${peer_dir}/ehss_casadi_peer.h
    COMMAND "${casadi_python}" ${peer_generator} --out-dir ${peer_dir}
    DEPENDS ${peer_generator} ${CMAKE_CURRENT_SOURCE_DIR}/peer/casadi_tuning_law.py
    COMMENT "Generating the CasADi peer of the EHSS controller and closed loop"
    VERBATIM)
  # Generated C: no project warnings; the same optimization as the benchmark.
  add_library(backstep_casadi_peer STATIC ${peer_dir}/ehss_casadi_peer.c)
  target_include_directories(backstep_casadi_peer PUBLIC ${peer_dir})
  target_compile_options(backstep_casadi_peer PRIVATE -O3 -march=native)
  # The chain benchmark's peers, one per order (n = 8: ~24k instructions, ~16 s at -O3).
  set(chain_peer_generator ${CMAKE_CURRENT_SOURCE_DIR}/peer/generate_casadi_chain_peer.py)
  set(chain_peer_sources)
  foreach(order RANGE 2 8)
    add_custom_command(
      OUTPUT ${peer_dir}/chain${order}_casadi_peer.c ${peer_dir}/chain${order}_casadi_peer.h
      COMMAND "${casadi_python}" ${chain_peer_generator} --order ${order} --out-dir ${peer_dir}
      DEPENDS ${chain_peer_generator} ${CMAKE_CURRENT_SOURCE_DIR}/peer/casadi_tuning_law.py
      COMMENT "Generating the CasADi peer of the order-${order} chain controller"
      VERBATIM)
    list(APPEND chain_peer_sources ${peer_dir}/chain${order}_casadi_peer.c)
  endforeach()
  target_sources(backstep_casadi_peer PRIVATE ${chain_peer_sources})
  message(STATUS "backstep: CasADi found (${casadi_python}), benchmarks include the CasADi peer")
else()
  message(STATUS "backstep: CasADi not importable by python3, the CasADi peer benchmarks will "
                 "report an error (python3 -m pip install casadi, then reconfigure)")
endif()

# ---- the benchmark binary ----
# The runner (backstep_ehss_runner_sources, src/CMakeLists.txt) is compiled in rather than linked
# from backstep::ehss_simulation: the library's inline functions and Eigen's alignment (16 vs 64 bytes with AVX-512) would otherwise
# differ between -march=native code and the library's, and the linker keeps one of each.
add_executable(backstep_bench
  bench_controller.cpp
  bench_chain.cpp
  bench_simulation.cpp
  heap_counter.cpp
  ${backstep_ehss_runner_sources})
target_include_directories(backstep_bench PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)  # tests/test_plants.hpp
find_package(Threads REQUIRED)
target_link_libraries(backstep_bench PRIVATE
  backstep::sim benchmark::benchmark_main Threads::Threads backstep_warnings)
target_compile_options(backstep_bench PRIVATE -O3 -march=native)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12's AVX-512 intrinsics initialize their "undefined" vectors from themselves, which
  # Eigen's reductions inline into -Wuninitialized noise (GCC bug 105593, fixed in GCC 13).
  target_compile_options(backstep_bench PRIVATE -Wno-uninitialized -Wno-maybe-uninitialized)
endif()
target_compile_definitions(backstep_bench PRIVATE
  BACKSTEP_HAVE_CASADI_PEER=${backstep_have_casadi_peer})
# The chain's generated controllers, n = 2..8 (tests/ check them against the dual path).
foreach(order RANGE 2 8)
  backstep_generate_controller(TARGET backstep_bench PLANT ${PROJECT_SOURCE_DIR}/tests/test_plants.hpp
    CLASS "backstep::test::ParametricChain<${order}>" NAME Chain${order}Law)
endforeach()
if(backstep_have_casadi_peer)
  target_link_libraries(backstep_bench PRIVATE backstep_casadi_peer)
endif()

# ---- the peer's agreement with our controllers and closed loop ----
if(backstep_have_casadi_peer AND BACKSTEP_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_executable(test_casadi_peer test_casadi_peer.cpp)
  target_include_directories(test_casadi_peer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(test_casadi_peer PRIVATE
    backstep::ehss_simulation backstep_casadi_peer backstep_warnings GTest::gtest_main)
  gtest_discover_tests(test_casadi_peer DISCOVERY_TIMEOUT 60 NO_PRETTY_VALUES)
endif()

# ---- the controller FMU against the library it wraps (with -DBACKSTEP_BUILD_FMUS=ON) ----
if(TARGET backstep_ehss_controller)
  add_executable(backstep_bench_fmu bench_fmu.cpp)
  target_include_directories(backstep_bench_fmu PRIVATE ${BACKSTEP_FMI2_INCLUDE_DIR})
  target_link_libraries(backstep_bench_fmu PRIVATE backstep::ehss_simulation benchmark::benchmark ${CMAKE_DL_LIBS}
                                                   backstep_warnings)
  target_compile_definitions(backstep_bench_fmu PRIVATE
    BACKSTEP_CONTROLLER_FMU_LIBRARY="$<TARGET_FILE:backstep_ehss_controller>"
    BACKSTEP_CONTROLLER_FMU_DESCRIPTION="${PROJECT_BINARY_DIR}/fmi/backstep_ehss_controller/modelDescription.xml")
  add_dependencies(backstep_bench_fmu backstep_ehss_controller_fmu)
endif()
