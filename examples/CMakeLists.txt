# The README's example, compiled and run so that it cannot rot.
add_executable(example_own_plant own_plant.cpp)
target_link_libraries(example_own_plant PRIVATE backstep::backstep backstep_warnings)
add_test(NAME Example.OwnPlantTracksAndLearnsItsParameters COMMAND example_own_plant)
add_test(NAME Example.ReadmeShowsTheCompiledCode
         COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md
                 -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/own_plant.cpp
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_readme_example.cmake)
