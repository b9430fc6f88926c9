# A project that uses an installed backstep through find_package, as a user's would: the dual
# path on one plant, and a closed-form controller generated at build time for a plant of its own.
cmake_minimum_required(VERSION 3.16)
project(backstep_consumer LANGUAGES CXX)
find_package(backstep 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE backstep::backstep)
backstep_generate_controller(TARGET consumer PLANT motor_plant.hpp CLASS consumer::MotorPlant
                             NAME MotorLaw NAMESPACE consumer::generated)
