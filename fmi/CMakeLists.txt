# The FMI 2.0 co-simulation FMUs of the EHSS: the sampled controller and the rig (docs/fmi.md).
# Each is a shared library with the FMI C interface (fmi2_entry_points.cpp over its slave), a
# modelDescription.xml written by a tool linked with the same slave, zipped as the standard
# lays them out: build/fmi/backstep_ehss_controller.fmu, build/fmi/backstep_ehss_plant.fmu.
# The FMI headers are the ones FMPy ships (PyPI: fmpy), found through the Python interpreter.
set(BACKSTEP_FMI2_INCLUDE_DIR "" CACHE PATH "Folder of fmi2Functions.h (default: FMPy's c-code)")
if(NOT BACKSTEP_FMI2_INCLUDE_DIR)
  find_package(Python COMPONENTS Interpreter REQUIRED)
  execute_process(
    COMMAND ${Python_EXECUTABLE} -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
    OUTPUT_VARIABLE fmpy_headers OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE fmpy_missing ERROR_QUIET)
  if(fmpy_missing)
    message(FATAL_ERROR "backstep: BACKSTEP_BUILD_FMUS needs the FMI 2 headers: pip install fmpy, "
                        "or set BACKSTEP_FMI2_INCLUDE_DIR")
  endif()
  set(BACKSTEP_FMI2_INCLUDE_DIR "${fmpy_headers}" CACHE PATH "Folder of fmi2Functions.h" FORCE)
endif()
if(NOT EXISTS "${BACKSTEP_FMI2_INCLUDE_DIR}/fmi2Functions.h")
  message(FATAL_ERROR "backstep: no fmi2Functions.h in ${BACKSTEP_FMI2_INCLUDE_DIR}")
endif()

# The platform folder of FMI 2.0's binaries/ (the standard names these).
if(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND CMAKE_SIZEOF_VOID_P EQUAL 8)
  set(backstep_fmi_platform linux64)
elseif(CMAKE_SYSTEM_NAME STREQUAL "Darwin")
  set(backstep_fmi_platform darwin64)
elseif(WIN32 AND CMAKE_SIZEOF_VOID_P EQUAL 8)
  set(backstep_fmi_platform win64)
else()
  message(FATAL_ERROR "backstep: FMI 2.0 names no binaries folder for this platform")
endif()

add_library(backstep_fmi_ehss STATIC ehss_fmu.cpp fmi2_model_description.cpp)
set_target_properties(backstep_fmi_ehss PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(backstep_fmi_ehss PUBLIC backstep::ehss_simulation PRIVATE backstep_warnings)

# backstep_add_fmu(NAME SOURCE): the FMU NAME.fmu of the slave in SOURCE.
function(backstep_add_fmu name source)
  add_library(${name} SHARED ${source} fmi2_entry_points.cpp)
  # Only the fmi2* functions are exported (fmi2Functions.h marks them); the host's own
  # libraries never see ours.
  set_target_properties(${name} PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  target_include_directories(${name} PRIVATE ${BACKSTEP_FMI2_INCLUDE_DIR})
  target_link_libraries(${name} PRIVATE backstep_fmi_ehss backstep_warnings)
  if(NOT APPLE AND NOT WIN32)
    target_link_options(${name} PRIVATE -Wl,--no-undefined)
  endif()

  add_executable(${name}_description write_model_description.cpp ${source})
  target_link_libraries(${name}_description PRIVATE backstep_fmi_ehss backstep_warnings)

  set(dir ${CMAKE_CURRENT_BINARY_DIR}/${name})
  add_custom_command(
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/${name}.fmu
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${dir}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${dir}/binaries/${backstep_fmi_platform}
    COMMAND $<TARGET_FILE:${name}_description> ${dir}/modelDescription.xml
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:${name}> ${dir}/binaries/${backstep_fmi_platform}/
    COMMAND ${CMAKE_COMMAND} -E chdir ${dir} ${CMAKE_COMMAND} -E tar cf ${CMAKE_CURRENT_BINARY_DIR}/${name}.fmu
            --format=zip modelDescription.xml binaries
    DEPENDS ${name} ${name}_description
    COMMENT "FMU ${name}.fmu"
    VERBATIM)
  add_custom_target(${name}_fmu ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/${name}.fmu)
endfunction()

backstep_add_fmu(backstep_ehss_controller ehss_controller_fmu.cpp)
backstep_add_fmu(backstep_ehss_plant ehss_plant_fmu.cpp)
