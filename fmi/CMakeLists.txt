# The FMUs of the EHSS (docs/fmi.md): the sampled controller and the rig, built as
# build/fmi/backstep_ehss_controller.fmu and build/fmi/backstep_ehss_plant.fmu by
# backstep_add_fmu() (cmake/BackstepFmu.cmake) from the FMI sources of this folder; and, by
# backstep_add_controller_fmu() as a user's own plant gets one, the controller FMU of the
# consumer project's motor (tests/consumer), with damping and projection: every kind of variable
# that function writes, tested in fmi/tests.
add_library(backstep_fmi_ehss STATIC ehss/ehss_fmu.cpp)
set_target_properties(backstep_fmi_ehss PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(backstep_fmi_ehss PUBLIC backstep::ehss_simulation PRIVATE backstep_warnings)

foreach(unit controller plant)
  backstep_add_fmu(backstep_ehss_${unit} SOURCES ehss/ehss_${unit}_fmu.cpp LINK_LIBRARIES backstep_fmi_ehss)
endforeach()
backstep_add_controller_fmu(NAME backstep_motor_controller PLANT ${PROJECT_SOURCE_DIR}/tests/consumer/motor_plant.hpp
                            CLASS consumer::MotorPlant DAMPING PROJECTION
                            DESCRIPTION "The sampled tuning-function controller of the consumer project's motor")
foreach(target backstep_ehss_controller backstep_ehss_plant backstep_motor_controller)
  target_link_libraries(${target} PRIVATE backstep_warnings)
  target_link_libraries(${target}_description PRIVATE backstep_warnings)
endforeach()
