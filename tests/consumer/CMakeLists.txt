# A project that uses an installed backstep through find_package, as a user's would: the dual
# path on one plant, and a closed-form controller generated at build time for a plant of its own;
# with BACKSTEP_CONSUMER_FMU, the controller FMU of that plant (motor_controller.fmu), which
# fmu_closed_loop.py runs in FMPy.
cmake_minimum_required(VERSION 3.16)
project(backstep_consumer LANGUAGES CXX)
find_package(backstep 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE backstep::backstep)
backstep_generate_controller(TARGET consumer PLANT motor_plant.hpp CLASS consumer::MotorPlant
                             NAME MotorLaw NAMESPACE consumer::generated)
option(BACKSTEP_CONSUMER_FMU "Build the motor's controller FMU (needs the FMI headers: pip install fmpy)" OFF)
if(BACKSTEP_CONSUMER_FMU)
  backstep_add_controller_fmu(NAME motor_controller PLANT motor_plant.hpp CLASS consumer::MotorPlant)
endif()
