# The generator of the committed EHSS law (a developer tool: users generate their own plants'
# laws with backstep_generate_controller(), which builds the same kind of program).
add_executable(generate_ehss_law generate_ehss_law.cpp)
target_link_libraries(generate_ehss_law PRIVATE backstep::backstep backstep_warnings)
target_compile_options(generate_ehss_law PRIVATE -O2)
set(ehss_law_header ${PROJECT_SOURCE_DIR}/include/backstep/ehss/detail/tuning_law_generated.hpp)
set(ehss_law_arguments --output ${ehss_law_header} --namespace backstep::ehss::detail --name TuningLaw)
add_custom_target(regenerate_ehss_law
  COMMAND generate_ehss_law ${ehss_law_arguments}
  COMMENT "Regenerating ${ehss_law_header}"
  VERBATIM)
if(BACKSTEP_BUILD_TESTS)
  # The committed EHSS law is what the generator derives from ehss/model.hpp today.
  add_test(NAME GeneratedCode.EhssLawIsUpToDate COMMAND generate_ehss_law ${ehss_law_arguments} --check)
endif()
if(BACKSTEP_BUILD_TESTS)
  # The generator's command line: bad arguments are named (exit 2), and --check fails (exit 1)
  # on a file that is not the law.
  add_test(NAME GeneratedCode.GeneratorNamesABadArgument
           COMMAND generate_ehss_law --output unused.hpp --namespace n --name S --gamma bogus)
  set_tests_properties(GeneratedCode.GeneratorNamesABadArgument PROPERTIES
    PASS_REGULAR_EXPRESSION "--gamma takes diagonal or full")
  add_test(NAME GeneratedCode.CheckFailsOnAFileThatIsNotTheLaw
           COMMAND generate_ehss_law --output ${PROJECT_SOURCE_DIR}/CMakeLists.txt
                   --namespace backstep::ehss::detail --name TuningLaw --check)
  set_tests_properties(GeneratedCode.CheckFailsOnAFileThatIsNotTheLaw PROPERTIES WILL_FAIL TRUE)
endif()
