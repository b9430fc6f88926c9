# backstep::ehss_simulation: the EHSS scenario runner, compiled once for the front ends.
add_library(backstep_ehss_simulation STATIC ehss_simulation.cpp)
add_library(backstep::ehss_simulation ALIAS backstep_ehss_simulation)
target_link_libraries(backstep_ehss_simulation PUBLIC backstep::sim PRIVATE backstep_warnings)
