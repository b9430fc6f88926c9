# A project that asks for the installed package's simulation component (SUNDIALS CVODE).
cmake_minimum_required(VERSION 3.16)
project(backstep_consumer_sim LANGUAGES CXX)
find_package(backstep 0.1 CONFIG REQUIRED COMPONENTS sim)
add_executable(consumer_sim main.cpp)
target_link_libraries(consumer_sim PRIVATE backstep::sim)
