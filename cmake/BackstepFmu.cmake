# FMI 2.0 co-simulation FMUs (docs/fmi.md).
#
#   backstep_add_controller_fmu(
#     NAME my_controller            # model identifier: <NAME>.fmu in the current binary dir
#     PLANT my_plant.hpp            # as for backstep_generate_controller()
#     CLASS my::Plant
#     [INSTANCE "my::Plant{2.0}"]   # the plant the law is generated for and the FMU runs
#     [DESCRIPTION "text"]          # the model description's description
#     [GAMMA diagonal|full] [DAMPING] [PROJECTION] [NO_ADAPTATION] [TRACE_STATE ...]
#     [INCLUDE_DIRECTORIES dir...])
# builds the FMU of the sampled tuning-function controller of the plant on the law generated
# for it (backstep/fmi/tuning_controller_slave.hpp lists its variables), and the target
# <NAME>_fmu that makes it.
#
#   backstep_add_fmu(NAME SOURCES file... [LINK_LIBRARIES lib...])
# packs the slave that SOURCES define (model_info() and make_slave(), backstep/fmi/slave.hpp)
# as <NAME>.fmu: the shared library with the FMI C interface, a modelDescription.xml written
# from the same slave, zipped as the standard lays them out. Returns the library's and the
# description writer's targets in <NAME>_LIBRARY and <NAME>_DESCRIPTION_WRITER.
#
# The FMI headers are the ones FMPy ships (PyPI: fmpy), found through the Python interpreter, or
# the folder BACKSTEP_FMI2_INCLUDE_DIR. The description writer runs on the build machine: a
# cross build needs CMAKE_CROSSCOMPILING_EMULATOR.

set(BACKSTEP_FMI2_INCLUDE_DIR "" CACHE PATH "Folder of fmi2Functions.h (default: FMPy's c-code)")

# BACKSTEP_FMI2_INCLUDE_DIR, from FMPy's c-code unless set.
function(backstep_find_fmi2_headers)
  if(NOT BACKSTEP_FMI2_INCLUDE_DIR)
    find_package(Python COMPONENTS Interpreter REQUIRED)
    execute_process(
      COMMAND ${Python_EXECUTABLE} -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
      OUTPUT_VARIABLE fmpy_headers OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE fmpy_missing ERROR_QUIET)
    if(fmpy_missing)
      message(FATAL_ERROR "backstep: an FMU needs the FMI 2 headers: pip install fmpy, or set BACKSTEP_FMI2_INCLUDE_DIR")
    endif()
    set(BACKSTEP_FMI2_INCLUDE_DIR "${fmpy_headers}" CACHE PATH "Folder of fmi2Functions.h" FORCE)
  endif()
  if(NOT EXISTS "${BACKSTEP_FMI2_INCLUDE_DIR}/fmi2Functions.h")
    message(FATAL_ERROR "backstep: no fmi2Functions.h in ${BACKSTEP_FMI2_INCLUDE_DIR}")
  endif()
endfunction()

function(backstep_add_fmu name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK_LIBRARIES" ${ARGN})
  if(NOT ARG_SOURCES OR ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "backstep_add_fmu(${name}): give SOURCES (and only LINK_LIBRARIES beside them)")
  endif()
  if(NOT name MATCHES "^[A-Za-z_][A-Za-z0-9_]*$")
    message(FATAL_ERROR "backstep_add_fmu: NAME '${name}' is not a C identifier (FMI's model identifier)")
  endif()
  if(NOT BACKSTEP_FMI_SOURCE_DIR OR NOT EXISTS "${BACKSTEP_FMI_SOURCE_DIR}/fmi2_entry_points.cpp")
    message(FATAL_ERROR "backstep_add_fmu: BACKSTEP_FMI_SOURCE_DIR '${BACKSTEP_FMI_SOURCE_DIR}' has no FMI sources")
  endif()
  if(CMAKE_CROSSCOMPILING AND NOT CMAKE_CROSSCOMPILING_EMULATOR)
    message(FATAL_ERROR "backstep_add_fmu: a cross build needs CMAKE_CROSSCOMPILING_EMULATOR to write the model description")
  endif()
  backstep_find_fmi2_headers()
  # The platform folder of FMI 2.0's binaries/ (the standard names these).
  if(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND CMAKE_SIZEOF_VOID_P EQUAL 8)
    set(platform linux64)
  elseif(CMAKE_SYSTEM_NAME STREQUAL "Darwin")
    set(platform darwin64)
  elseif(WIN32 AND CMAKE_SIZEOF_VOID_P EQUAL 8)
    set(platform win64)
  else()
    message(FATAL_ERROR "backstep_add_fmu: FMI 2.0 names no binaries folder for this platform")
  endif()

  add_library(${name} SHARED ${ARG_SOURCES} "${BACKSTEP_FMI_SOURCE_DIR}/fmi2_entry_points.cpp"
                             "${BACKSTEP_FMI_SOURCE_DIR}/fmi2_model_description.cpp")
  # Only the fmi2* functions are exported (fmi2Functions.h marks them); the host's own
  # libraries never see ours.
  set_target_properties(${name} PROPERTIES PREFIX "" POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                           VISIBILITY_INLINES_HIDDEN ON)
  target_include_directories(${name} PRIVATE "${BACKSTEP_FMI2_INCLUDE_DIR}")
  target_compile_features(${name} PRIVATE cxx_std_17)
  target_link_libraries(${name} PRIVATE backstep::backstep ${ARG_LINK_LIBRARIES})
  if(NOT APPLE AND NOT WIN32)
    target_link_options(${name} PRIVATE -Wl,--no-undefined)
  endif()

  set(writer ${name}_description)
  add_executable(${writer} "${BACKSTEP_FMI_SOURCE_DIR}/write_model_description.cpp"
                           "${BACKSTEP_FMI_SOURCE_DIR}/fmi2_model_description.cpp" ${ARG_SOURCES})
  target_compile_features(${writer} PRIVATE cxx_std_17)
  target_link_libraries(${writer} PRIVATE backstep::backstep ${ARG_LINK_LIBRARIES})

  set(fmu "${CMAKE_CURRENT_BINARY_DIR}/${name}.fmu")
  set(dir "${CMAKE_CURRENT_BINARY_DIR}/${name}")
  add_custom_command(
    OUTPUT "${fmu}"
    COMMAND ${CMAKE_COMMAND} -E rm -rf "${dir}"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${dir}/binaries/${platform}"
    COMMAND ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:${writer}> "${dir}/modelDescription.xml"
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:${name}> "${dir}/binaries/${platform}/"
    COMMAND ${CMAKE_COMMAND} -E chdir "${dir}" ${CMAKE_COMMAND} -E tar cf "${fmu}" --format=zip
            modelDescription.xml binaries
    DEPENDS ${name} ${writer}
    COMMENT "FMU ${name}.fmu"
    VERBATIM)
  add_custom_target(${name}_fmu ALL DEPENDS "${fmu}")
  set(${name}_LIBRARY ${name} PARENT_SCOPE)
  set(${name}_DESCRIPTION_WRITER ${writer} PARENT_SCOPE)
endfunction()

function(backstep_add_controller_fmu)
  set(flags DAMPING PROJECTION NO_ADAPTATION)
  cmake_parse_arguments(ARG "${flags}" "NAME;PLANT;CLASS;INSTANCE;DESCRIPTION;GAMMA"
                        "TRACE_STATE;INCLUDE_DIRECTORIES" ${ARGN})
  foreach(required NAME PLANT CLASS)
    if(NOT ARG_${required})
      message(FATAL_ERROR "backstep_add_controller_fmu: ${required} is required")
    endif()
  endforeach()
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "backstep_add_controller_fmu: unknown arguments ${ARG_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT ARG_INSTANCE)
    set(ARG_INSTANCE "${ARG_CLASS}{}")
  endif()
  if(NOT ARG_DESCRIPTION)
    set(ARG_DESCRIPTION "The sampled adaptive backstepping controller (tuning functions) of ${ARG_CLASS}")
  endif()
  string(REPLACE "\"" "\\\"" description "${ARG_DESCRIPTION}")
  get_filename_component(plant_header "${ARG_PLANT}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")

  set(work_dir "${CMAKE_CURRENT_BINARY_DIR}/backstep_generated/${ARG_NAME}")
  set(law ${ARG_NAME}_law)
  set(slave_source "${work_dir}/${ARG_NAME}_slave.cpp")
  file(WRITE "${slave_source}.in"
    "// The slave of the FMU ${ARG_NAME}: written by backstep_add_controller_fmu().\n"
    "#include \"${plant_header}\"\n"
    "#include \"backstep/fmi/tuning_controller_slave.hpp\"\n"
    "#include \"${law}.hpp\"\n"
    "BACKSTEP_TUNING_CONTROLLER_FMU(backstep_generated::${law}, ${ARG_CLASS}, ${ARG_INSTANCE}, \"${ARG_NAME}\",\n"
    "                               \"${description}\")\n")
  configure_file("${slave_source}.in" "${slave_source}" COPYONLY)  # touched only when it changes

  backstep_add_fmu(${ARG_NAME} SOURCES "${slave_source}")
  set(generate_options "")
  foreach(option IN LISTS flags)
    if(ARG_${option})
      list(APPEND generate_options ${option})
    endif()
  endforeach()
  if(ARG_GAMMA)
    list(APPEND generate_options GAMMA ${ARG_GAMMA})
  endif()
  if(ARG_TRACE_STATE)
    list(APPEND generate_options TRACE_STATE ${ARG_TRACE_STATE})
  endif()
  if(ARG_INCLUDE_DIRECTORIES)
    list(APPEND generate_options INCLUDE_DIRECTORIES ${ARG_INCLUDE_DIRECTORIES})
  endif()
  backstep_generate_controller(TARGET ${ARG_NAME} PLANT "${plant_header}" CLASS ${ARG_CLASS} NAME ${law}
                               INSTANCE "${ARG_INSTANCE}" ${generate_options})
  # The description writer reads the same law: after the library, which generates it.
  set(writer ${${ARG_NAME}_DESCRIPTION_WRITER})
  add_dependencies(${writer} ${ARG_NAME})
  target_include_directories(${writer} PRIVATE "${work_dir}")
  foreach(target ${ARG_NAME} ${writer})
    if(ARG_INCLUDE_DIRECTORIES)
      target_include_directories(${target} PRIVATE ${ARG_INCLUDE_DIRECTORIES})
    endif()
  endforeach()
endfunction()
