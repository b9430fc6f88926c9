# backstep._core: the EHSS application for Python (pybind11), installed into the package by
# scikit-build-core (component "python", see pyproject.toml).
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.12 CONFIG REQUIRED)

pybind11_add_module(backstep_python_core MODULE src/core_module.cpp)
set_target_properties(backstep_python_core PROPERTIES OUTPUT_NAME _core)
target_link_libraries(backstep_python_core PRIVATE backstep::ehss_simulation backstep_warnings)
target_compile_definitions(backstep_python_core PRIVATE BACKSTEP_VERSION="${PROJECT_VERSION}")
install(TARGETS backstep_python_core LIBRARY DESTINATION backstep COMPONENT python)
