# The generator of the committed EHSS law (a developer tool: users generate their own plants'
# laws with backstep_generate_controller(), which builds the same kind of program).
add_executable(generate_ehss_law generate_ehss_law.cpp)
target_link_libraries(generate_ehss_law PRIVATE backstep::backstep backstep_warnings)
target_compile_options(generate_ehss_law PRIVATE -O2)
# The committed EHSS laws: the thesis design's (plain), the robust design's (damping and
# projection) and the modular design's (damping, no adaptation).
set(ehss_law_dir ${PROJECT_SOURCE_DIR}/include/backstep/ehss/detail)
set(regenerate_commands)
function(backstep_ehss_law file name)
  set(arguments --output ${ehss_law_dir}/${file} --namespace backstep::ehss::detail --name ${name} ${ARGN})
  set(regenerate_commands ${regenerate_commands} COMMAND generate_ehss_law ${arguments} PARENT_SCOPE)
  if(BACKSTEP_BUILD_TESTS)
    # The committed law is what the generator derives from ehss/model.hpp today.
    add_test(NAME GeneratedCode.EhssLawIsUpToDate.${name} COMMAND generate_ehss_law ${arguments} --check)
  endif()
endfunction()
backstep_ehss_law(tuning_law_generated.hpp TuningLaw)
backstep_ehss_law(robust_law_generated.hpp RobustTuningLaw --damping --projection)
backstep_ehss_law(modular_law_generated.hpp ModularLaw --damping --no-adaptation)
add_custom_target(regenerate_ehss_law ${regenerate_commands}
  COMMENT "Regenerating the EHSS laws in ${ehss_law_dir}"
  VERBATIM)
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
