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
#     [DAMPING]                     # nonlinear damping κ_w, κ_θ, κ_x as inputs
#     [PROJECTION]                  # projection onto box bounds of the estimates as inputs
#     [NO_ADAPTATION]               # Γ = 0, γ = 0 built in: the modular design's law
#     [TRACE_STATE 0.1 0 ...]       # state at which comparisons in the plant are decided (default 0)
#     [INCLUDE_DIRECTORIES dir...]) # more include directories the plant header needs
#
# A generator program (the plant header plus backstep/codegen/generator.hpp) is built for the
# build machine and run there. When cross-compiling (without CMAKE_CROSSCOMPILING_EMULATOR) it is
# built in a project of its own with the host compiler BACKSTEP_HOST_CXX_COMPILER (default:
# c++), not the target's toolchain, whose programs the build machine cannot run. Its output, <binary dir>/backstep_generated/<TARGET>/<NAME>.hpp, is regenerated
# when the plant header changes, and the target gets that directory as a private include
# directory: #include "<NAME>.hpp". Defines the cache-free variable <NAME>_GENERATOR (the
# generator target's name).
function(backstep_generate_controller)
  cmake_parse_arguments(ARG "DAMPING;PROJECTION;NO_ADAPTATION" "TARGET;PLANT;CLASS;NAME;NAMESPACE;INSTANCE;GAMMA"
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
  if(CMAKE_CROSSCOMPILING AND NOT CMAKE_CROSSCOMPILING_EMULATOR)
    backstep_add_host_generator(${generator} "${main_source}" "${work_dir}/${ARG_NAME}_host" generator_program
                                ${ARG_INCLUDE_DIRECTORIES})
  else()
    add_executable(${generator} "${main_source}")
    target_link_libraries(${generator} PRIVATE backstep::backstep)
    target_compile_features(${generator} PRIVATE cxx_std_17)
    if(ARG_INCLUDE_DIRECTORIES)
      target_include_directories(${generator} PRIVATE ${ARG_INCLUDE_DIRECTORIES})
    endif()
    if(NOT MSVC)
      target_compile_options(${generator} PRIVATE -O2)  # derivation speed, whatever the build type
    endif()
    set(generator_program ${generator})
  endif()

  set(arguments --output "${header}" --namespace "${ARG_NAMESPACE}" --name "${ARG_NAME}" --gamma ${ARG_GAMMA})
  foreach(option DAMPING PROJECTION NO_ADAPTATION)
    if(ARG_${option})
      string(TOLOWER "${option}" flag)
      string(REPLACE "_" "-" flag "${flag}")
      list(APPEND arguments --${flag})
    endif()
  endforeach()
  if(ARG_PROJECTION AND ARG_NO_ADAPTATION)
    message(FATAL_ERROR "backstep_generate_controller: PROJECTION needs adaptation (not NO_ADAPTATION)")
  endif()
  if(ARG_TRACE_STATE)
    string(REPLACE ";" "," trace_state "${ARG_TRACE_STATE}")
    list(APPEND arguments --trace-state "${trace_state}")
  endif()
  add_custom_command(
    OUTPUT "${header}"
    COMMAND ${generator_program} ${arguments}
    DEPENDS ${generator} "${plant_header}"
    COMMENT "Generating the closed-form controller ${ARG_NAME} of ${ARG_CLASS}"
    VERBATIM)
  target_sources(${ARG_TARGET} PRIVATE "${header}")
  target_include_directories(${ARG_TARGET} PRIVATE "${work_dir}")
  set(${ARG_NAME}_GENERATOR ${generator} PARENT_SCOPE)
endfunction()

# The generator of a cross build: `source` compiled by the host compiler in a project of its own
# (an ExternalProject named `name`), with backstep's and Eigen's headers and `ARGN` as include
# directories; `program_variable` receives the path of the program it builds.
function(backstep_add_host_generator name source host_dir program_variable)
  include(ExternalProject)
  if(NOT BACKSTEP_HOST_CXX_COMPILER)
    set(BACKSTEP_HOST_CXX_COMPILER c++)
  endif()
  file(WRITE "${host_dir}/CMakeLists.txt.in"
    "cmake_minimum_required(VERSION 3.16)\n"
    "project(backstep_host_generator LANGUAGES CXX)\n"
    "add_executable(generator \"${source}\")\n"
    "target_include_directories(generator PRIVATE \${BACKSTEP_GENERATOR_INCLUDES})\n"
    "target_compile_features(generator PRIVATE cxx_std_17)\n"
    "target_compile_options(generator PRIVATE -O2)\n")
  configure_file("${host_dir}/CMakeLists.txt.in" "${host_dir}/CMakeLists.txt" COPYONLY)
  # One argument, its list separated by "|" (LIST_SEPARATOR turns it back into ";").
  set(includes
      "$<JOIN:$<TARGET_PROPERTY:backstep::backstep,INTERFACE_INCLUDE_DIRECTORIES>,|>"
      "$<JOIN:$<TARGET_PROPERTY:Eigen3::Eigen,INTERFACE_INCLUDE_DIRECTORIES>,|>" ${ARGN})
  string(JOIN "|" includes ${includes})
  set(program "${host_dir}/build/generator${CMAKE_HOST_EXECUTABLE_SUFFIX}")
  ExternalProject_Add(${name}
    SOURCE_DIR "${host_dir}"
    BINARY_DIR "${host_dir}/build"
    LIST_SEPARATOR "|"
    CMAKE_ARGS "-DCMAKE_CXX_COMPILER=${BACKSTEP_HOST_CXX_COMPILER}" -DCMAKE_BUILD_TYPE=Release
               "-DBACKSTEP_GENERATOR_INCLUDES=${includes}"
    BUILD_ALWAYS TRUE  # a no-op unless the generator's source changed
    INSTALL_COMMAND ""
    BUILD_BYPRODUCTS "${program}")
  set(${program_variable} "${program}" PARENT_SCOPE)
endfunction()
