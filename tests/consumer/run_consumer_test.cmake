# ctest driver: install backstep from BUILD_DIR into a fresh prefix, then configure, build and
# run the consumer projects against it:
#  - consumer/ (the core and a generated controller) with SUNDIALS and OpenMP made unfindable:
#    the core needs only Eigen;
#  - consumer_sim/ (find_package(backstep COMPONENTS sim)): CVODE through the package; and with
#    SUNDIALS unfindable its configure fails naming SUNDIALS;
#  - consumer/ cross-compiled (CMAKE_SYSTEM_NAME set) with a "target" compiler whose programs
#    cannot run here: the controller generator must be built for the build machine;
#  - with PYTHON (an interpreter with FMPy): consumer/ with its controller FMU, run in closed loop
#    by fmu_closed_loop.py against the trace of the same sampled loop on the dual path.
foreach(variable BUILD_DIR SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${variable})
    message(FATAL_ERROR "run_consumer_test: ${variable} not set")
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE result OUTPUT_VARIABLE output ERROR_VARIABLE output)
  if(NOT result EQUAL 0)
    message(FATAL_ERROR "failed (${result}): ${ARGN}\n${output}")
  endif()
endfunction()
run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")

run(${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/core" "-DCMAKE_PREFIX_PATH=${prefix}"
    -DCMAKE_DISABLE_FIND_PACKAGE_SUNDIALS=TRUE -DCMAKE_DISABLE_FIND_PACKAGE_OpenMP=TRUE)
run(${CMAKE_COMMAND} --build "${WORK_DIR}/core")
run("${WORK_DIR}/core/consumer")

set(sim_source "${SOURCE_DIR}/../consumer_sim")
run(${CMAKE_COMMAND} -S "${sim_source}" -B "${WORK_DIR}/sim" "-DCMAKE_PREFIX_PATH=${prefix}")
run(${CMAKE_COMMAND} --build "${WORK_DIR}/sim")
run("${WORK_DIR}/sim/consumer_sim")
execute_process(COMMAND ${CMAKE_COMMAND} -S "${sim_source}" -B "${WORK_DIR}/sim_without"
                        "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_DISABLE_FIND_PACKAGE_SUNDIALS=TRUE
                RESULT_VARIABLE result OUTPUT_VARIABLE output ERROR_VARIABLE output)
if(result EQUAL 0 OR NOT output MATCHES "SUNDIALS")
  message(FATAL_ERROR "COMPONENTS sim without SUNDIALS: expected a failed configure naming SUNDIALS\n${output}")
endif()

# The "target" compiler: the host's, but its programs ask for a dynamic loader that does not
# exist, as a cross compiler's would not run here.
find_program(host_cxx NAMES c++ g++ clang++ REQUIRED)
set(cross_cxx "${WORK_DIR}/cross-c++")
file(WRITE "${cross_cxx}" "#!/bin/sh\nexec \"${host_cxx}\" \"$@\" -Wl,--dynamic-linker=/nonexistent/ld.so\n")
file(CHMOD "${cross_cxx}" PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE)
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/cross" "-DCMAKE_PREFIX_PATH=${prefix}"
    -DCMAKE_SYSTEM_NAME=Linux "-DCMAKE_CXX_COMPILER=${cross_cxx}" "-DBACKSTEP_HOST_CXX_COMPILER=${host_cxx}")
run(${CMAKE_COMMAND} --build "${WORK_DIR}/cross")
if(NOT EXISTS "${WORK_DIR}/cross/consumer")
  message(FATAL_ERROR "the cross build made no consumer")
endif()
if(PYTHON)
  run(${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/fmu" "-DCMAKE_PREFIX_PATH=${prefix}"
      -DBACKSTEP_CONSUMER_FMU=ON "-DPython_EXECUTABLE=${PYTHON}")
  run(${CMAKE_COMMAND} --build "${WORK_DIR}/fmu")
  run("${WORK_DIR}/fmu/consumer" --sampled-trace "${WORK_DIR}/fmu/dual_trace.csv")
  execute_process(COMMAND "${PYTHON}" "${SOURCE_DIR}/fmu_closed_loop.py" "${WORK_DIR}/fmu/motor_controller.fmu"
                          --compare "${WORK_DIR}/fmu/dual_trace.csv"
                  RESULT_VARIABLE result OUTPUT_VARIABLE output ERROR_VARIABLE output)
  message(STATUS "${output}")
  if(NOT result EQUAL 0)
    message(FATAL_ERROR "the motor's controller FMU in FMPy failed (${result})")
  endif()
endif()
message(STATUS "consumers built against the installed package and ran")
