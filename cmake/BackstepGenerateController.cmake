# backstep_generate_controller(): generate the closed-form tuning-function controller of a plant
# description at build time and add the header to a target (docs/generated-controller.md).
#
#   backstep_generate_controller(
#     TARGET my_app                 # target that includes the generated header
#     PLANT my_plant.hpp            # header defining the plant class (relative: to the current source dir)
#     CLASS my::Plant               # the plant class
#     NAME MyPlantLaw               # struct of the generated law; header <NAME>.hpp
#     [NAMESPACE my::generated]     # namespace of the struct (default: backstep_generated)
#     [INSTANCE "my::Plant{2.0}"]   # expression of the plant instance (default: CLASS{})
#     [GAMMA diagonal|full]         # Γ input: its diagonal (default) or the full symmetric matrix
#     [TRACE_STATE 0.1 0 ...]       # state at which comparisons in the plant are decided (default 0)
#     [INCLUDE_DIRECTORIES dir...]) # more include directories the plant header needs
#
# A generator program (the plant header plus backstep/codegen/generator.hpp) is built for the
# host and run; its output, <binary dir>/backstep_generated/<TARGET>/<NAME>.hpp, is regenerated
# when the plant header changes, and the target gets that directory as a private include
# directory: #include "<NAME>.hpp". Defines the cache-free variable <NAME>_GENERATOR (the
# generator target's name).
function(backstep_generate_controller)
  cmake_parse_arguments(ARG "" "TARGET;PLANT;CLASS;NAME;NAMESPACE;INSTANCE;GAMMA"
                        "TRACE_STATE;INCLUDE_DIRECTORIES" ${ARGN})
  foreach(required TARGET PLANT CLASS NAME)
    if(NOT ARG_${required})
      message(FATAL_ERROR "backstep_generate_controller: ${required} is required")
    endif()
  endforeach()
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "backstep_generate_controller: unknown arguments ${ARG_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT TARGET ${ARG_TARGET})
    message(FATAL_ERROR "backstep_generate_controller: ${ARG_TARGET} is not a target")
  endif()
  if(NOT ARG_NAME MATCHES "^[A-Za-z_][A-Za-z0-9_]*$")
    message(FATAL_ERROR "backstep_generate_controller: NAME '${ARG_NAME}' is not a C++ identifier")
  endif()
  if(NOT ARG_NAMESPACE)
    set(ARG_NAMESPACE backstep_generated)
  endif()
  if(NOT ARG_INSTANCE)
    set(ARG_INSTANCE "${ARG_CLASS}{}")
  endif()
  if(NOT ARG_GAMMA)
    set(ARG_GAMMA diagonal)
  endif()
  if(NOT ARG_GAMMA MATCHES "^(diagonal|full)$")
    message(FATAL_ERROR "backstep_generate_controller: GAMMA must be diagonal or full, not '${ARG_GAMMA}'")
  endif()
  get_filename_component(plant_header "${ARG_PLANT}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
  if(NOT EXISTS "${plant_header}")
    message(FATAL_ERROR "backstep_generate_controller: PLANT ${plant_header} does not exist")
  endif()
  if(NOT TARGET backstep::backstep)
    message(FATAL_ERROR "backstep_generate_controller: needs the target backstep::backstep (find_package(backstep))")
  endif()

  set(work_dir "${CMAKE_CURRENT_BINARY_DIR}/backstep_generated/${ARG_TARGET}")
  set(main_source "${work_dir}/${ARG_NAME}_generator.cpp")
  set(header "${work_dir}/${ARG_NAME}.hpp")
  file(WRITE "${main_source}.in"
    "// Generator of ${ARG_NAME}: written by backstep_generate_controller().\n"
    "#include \"${plant_header}\"\n"
    "#include \"backstep/codegen/generator.hpp\"\n"
    "int main(int argc, char** argv) {\n"
    "  return backstep::codegen::generator_main(argc, argv, ${ARG_INSTANCE}, \"${ARG_CLASS}\");\n"
    "}\n")
  configure_file("${main_source}.in" "${main_source}" COPYONLY)  # touched only when it changes

  set(generator "${ARG_TARGET}_${ARG_NAME}_generator")
  add_executable(${generator} "${main_source}")
  target_link_libraries(${generator} PRIVATE backstep::backstep)
  target_compile_features(${generator} PRIVATE cxx_std_17)
  if(ARG_INCLUDE_DIRECTORIES)
    target_include_directories(${generator} PRIVATE ${ARG_INCLUDE_DIRECTORIES})
  endif()
  if(NOT MSVC)
    target_compile_options(${generator} PRIVATE -O2)  # derivation speed, whatever the build type
  endif()

  set(arguments --output "${header}" --namespace "${ARG_NAMESPACE}" --name "${ARG_NAME}" --gamma ${ARG_GAMMA})
  if(ARG_TRACE_STATE)
    string(REPLACE ";" "," trace_state "${ARG_TRACE_STATE}")
    list(APPEND arguments --trace-state "${trace_state}")
  endif()
  add_custom_command(
    OUTPUT "${header}"
    COMMAND ${generator} ${arguments}
    DEPENDS ${generator} "${plant_header}"
    COMMENT "Generating the closed-form controller ${ARG_NAME} of ${ARG_CLASS}"
    VERBATIM)
  target_sources(${ARG_TARGET} PRIVATE "${header}")
  target_include_directories(${ARG_TARGET} PRIVATE "${work_dir}")
  set(${ARG_NAME}_GENERATOR ${generator} PARENT_SCOPE)
endfunction()
