# backstep::ehss_simulation: the EHSS scenario runner, compiled once for the front ends.
# The runner, one file per concern (the fields, the rules, the run's parts, what the runs share,
# the adaptive controller's runs, PID's); the benchmark compiles the same files itself
# (bench/CMakeLists.txt).
set(backstep_ehss_runner_sources
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_simulation.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_scenario_schema.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_scenario_fields.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_scenario_rules.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_run_parts.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_runner.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_run_adaptive.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_run_pid.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/ehss_units.cpp)
set(backstep_ehss_runner_sources ${backstep_ehss_runner_sources} PARENT_SCOPE)
add_library(backstep_ehss_simulation STATIC ${backstep_ehss_runner_sources} scenarios/ehss_study.cpp
  scenarios/ehss_study_tables.cpp
  scenarios/example_266.cpp scenarios/ehss_options.cpp scenarios/ehss_identification.cpp)
add_library(backstep::ehss_simulation ALIAS backstep_ehss_simulation)
# Position-independent whether or not this build has the Python module, which links it into a
# shared object: one build of the library serves both (scripts/test.sh).
set_target_properties(backstep_ehss_simulation PROPERTIES POSITION_INDEPENDENT_CODE ON)
find_package(Threads REQUIRED)
target_link_libraries(backstep_ehss_simulation PUBLIC backstep::sim Threads::Threads PRIVATE backstep_warnings)

# Scenario files (TOML). Debian's libtomlplusplus-dev ships a CMake config and a pkg-config file.
find_package(tomlplusplus 3 CONFIG QUIET)
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(tomlplusplus REQUIRED IMPORTED_TARGET tomlplusplus>=3)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::tomlplusplus)
endif()
target_sources(backstep_ehss_simulation PRIVATE scenarios/ehss_scenario_file.cpp)
target_link_libraries(backstep_ehss_simulation PRIVATE tomlplusplus::tomlplusplus)
