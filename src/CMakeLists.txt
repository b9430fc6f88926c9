# backstep::ehss_simulation: the EHSS scenario runner, compiled once for the front ends.
add_library(backstep_ehss_simulation STATIC scenarios/ehss_simulation.cpp scenarios/ehss_study.cpp scenarios/example_266.cpp
  scenarios/ehss_options.cpp)
add_library(backstep::ehss_simulation ALIAS backstep_ehss_simulation)
find_package(Threads REQUIRED)
target_link_libraries(backstep_ehss_simulation PUBLIC backstep::sim Threads::Threads PRIVATE backstep_warnings)
