cmake_minimum_required(VERSION 3.16)
project(backstep VERSION 0.1.0
        DESCRIPTION "Adaptive backstepping with tuning functions, header-only C++17"
        LANGUAGES CXX)

if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(BACKSTEP_IS_TOP_LEVEL ON)
else()
  set(BACKSTEP_IS_TOP_LEVEL OFF)
endif()

option(BACKSTEP_BUILD_TESTS "Build the GoogleTest suite" ${BACKSTEP_IS_TOP_LEVEL})
option(BACKSTEP_BUILD_APPS "Build the ehss_sim command-line simulator" ${BACKSTEP_IS_TOP_LEVEL})
option(BACKSTEP_BUILD_BENCHMARKS "Build the Google Benchmark microbenchmarks" ${BACKSTEP_IS_TOP_LEVEL})
option(BACKSTEP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BACKSTEP_BUILD_FMUS "Build the FMI 2.0 co-simulation FMUs of the EHSS (needs FMPy's headers)" OFF)
option(BACKSTEP_BUILD_TOOLS "Build the developer tools (the generator of the committed EHSS law)" OFF)
# The Python extension backstep._core (python/); scikit-build-core (pyproject.toml) turns it on.
if(DEFINED SKBUILD)
  set(backstep_python_default ON)
else()
  set(backstep_python_default OFF)
endif()
option(BACKSTEP_BUILD_PYTHON "Build the Python extension module backstep._core" ${backstep_python_default})

if(BACKSTEP_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# ---- backstep::backstep: the generic core and the EHSS application (header-only) ----
add_library(backstep INTERFACE)
add_library(backstep::backstep ALIAS backstep)
target_include_directories(backstep INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(backstep INTERFACE cxx_std_17)
target_link_libraries(backstep INTERFACE Eigen3::Eigen)
# backstep_generate_controller(): the closed-form controller of a plant, generated at build time.
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/BackstepGenerateController.cmake)
# backstep_add_fmu(), backstep_add_controller_fmu(): FMI 2.0 co-simulation FMUs, from the FMI
# sources in fmi/ (installed with the package).
set(BACKSTEP_FMI_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/fmi)
set(BACKSTEP_FMI_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/backstep/fmi)
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/BackstepFmu.cmake)

# ---- backstep::sim: closed-loop simulation on SUNDIALS CVODE (header-only, optional) ----
find_package(SUNDIALS CONFIG QUIET)
if(SUNDIALS_FOUND)
  add_library(backstep_sim INTERFACE)
  add_library(backstep::sim ALIAS backstep_sim)
  set_target_properties(backstep_sim PROPERTIES EXPORT_NAME sim)
  # SUNDIALS 7 exports SUNDIALS::cvode; Debian's 6.4 only SUNDIALS::cvode_shared / _static.
  set(backstep_sundials_targets)
  foreach(component cvode arkode nvecserial sunmatrixdense sunlinsoldense)
    if(TARGET SUNDIALS::${component})
      list(APPEND backstep_sundials_targets SUNDIALS::${component})
    elseif(TARGET SUNDIALS::${component}_shared)
      list(APPEND backstep_sundials_targets SUNDIALS::${component}_shared)
    else()
      message(FATAL_ERROR "backstep: SUNDIALS component ${component} not found")
    endif()
  endforeach()
  target_link_libraries(backstep_sim INTERFACE backstep ${backstep_sundials_targets})
  message(STATUS "backstep: SUNDIALS ${SUNDIALS_VERSION} found, backstep::sim enabled")
else()
  message(STATUS "backstep: SUNDIALS not found, backstep::sim and ehss_sim disabled")
endif()

# ---- installation and package config ----
# Two export sets: the core (Eigen only) and the component `sim` (SUNDIALS), which a consumer
# asks for with find_package(backstep COMPONENTS sim).
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS backstep EXPORT backstepTargets)
install(EXPORT backstepTargets NAMESPACE backstep::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/backstep)
if(TARGET backstep_sim)
  install(TARGETS backstep_sim EXPORT backstepSimTargets)
  install(EXPORT backstepSimTargets NAMESPACE backstep::
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/backstep)
endif()
set(BACKSTEP_WITH_SIM ${SUNDIALS_FOUND})
configure_package_config_file(cmake/backstepConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/backstepConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/backstep
  PATH_VARS BACKSTEP_FMI_INSTALL_DIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/backstepConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/backstepConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/backstepConfigVersion.cmake
              ${CMAKE_CURRENT_SOURCE_DIR}/cmake/BackstepGenerateController.cmake
              ${CMAKE_CURRENT_SOURCE_DIR}/cmake/BackstepFmu.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/backstep)
install(FILES fmi/fmi2_entry_points.cpp fmi/fmi2_model_description.cpp fmi/write_model_description.cpp
        DESTINATION ${BACKSTEP_FMI_INSTALL_DIR})

# ---- project-internal builds ----
if(BACKSTEP_IS_TOP_LEVEL)
  set(CMAKE_CXX_EXTENSIONS OFF)
  add_library(backstep_warnings INTERFACE)  # project-internal targets only
  target_compile_options(backstep_warnings INTERFACE -Wall -Wextra -Wpedantic)
  if(BACKSTEP_SANITIZE)
    target_compile_options(backstep_warnings INTERFACE
      -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(backstep_warnings INTERFACE -fsanitize=address,undefined)
  endif()
endif()

# ---- API reference: `cmake --build build --target docs` (Doxygen, warnings are errors) ----
find_program(BACKSTEP_DOXYGEN doxygen)
if(BACKSTEP_IS_TOP_LEVEL AND BACKSTEP_DOXYGEN)
  add_custom_target(docs
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/docs
    COMMAND ${CMAKE_COMMAND} -E env BACKSTEP_DOCS_DIR=${PROJECT_BINARY_DIR}/docs ${BACKSTEP_DOXYGEN} docs/Doxyfile
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    COMMENT "Doxygen: ${PROJECT_BINARY_DIR}/docs/html/index.html"
    VERBATIM)
endif()

if(BACKSTEP_BUILD_PYTHON)
  if(NOT TARGET backstep_sim)
    message(FATAL_ERROR "backstep: the Python module needs SUNDIALS (CVODE); install libsundials-dev")
  endif()
endif()
if(TARGET backstep_sim AND (BACKSTEP_BUILD_APPS OR BACKSTEP_BUILD_TESTS OR BACKSTEP_BUILD_BENCHMARKS OR BACKSTEP_BUILD_PYTHON))
  add_subdirectory(src)
endif()
if(BACKSTEP_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(BACKSTEP_BUILD_APPS AND TARGET backstep_sim)
  add_subdirectory(apps)
endif()
if(BACKSTEP_BUILD_FMUS)
  if(NOT TARGET backstep_ehss_simulation)
    message(FATAL_ERROR "backstep: the FMUs need SUNDIALS (CVODE); install libsundials-dev")
  endif()
  add_subdirectory(fmi)
endif()
if(BACKSTEP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(examples)
endif()
if(BACKSTEP_IS_TOP_LEVEL AND (BACKSTEP_BUILD_TOOLS OR BACKSTEP_BUILD_TESTS))
  add_subdirectory(tools/backstep_codegen)  # the tests check the committed law with it
endif()
if(BACKSTEP_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
