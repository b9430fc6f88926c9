// The controller FMU's per-step cost as a host pays it, against the library it wraps:
//   ControllerUnitSample   EhssControllerUnit::sample, called directly (the library, linked)
//   ControllerFmuStep      the same sample through the FMU's C interface, loaded with dlopen as a
//                          host loads it: fmi2SetReal of the five readings, fmi2GetReal of u,
//                          fmi2DoStep
// Both run the modular design at 5 kHz on the same readings (the rig at rest), compiled alike
// (the project's Release flags, not -march=native). Run: build-bench/bench/backstep_bench_fmu.
#include <dlfcn.h>

#include <cstdarg>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include <benchmark/benchmark.h>

#include "backstep/scenarios/ehss_units.hpp"
#include "fmi2Functions.h"

namespace {

using backstep::scenarios::EhssScenario;

EhssScenario modular_at_5khz() {
  EhssScenario s = EhssScenario::defaults(backstep::scenarios::EhssCase::step);
  s.design = backstep::scenarios::EhssDesign::modular;
  s.sampling.sample_rate_hz = 5000.0;
  return s;
}

// An attribute of the element that names `name` in a model description ("" for the model's own).
std::string attribute(const std::string& xml, const std::string& name, const std::string& key) {
  std::size_t at = 0;
  if (!name.empty()) {
    at = xml.find("name=\"" + name + "\"");
    if (at == std::string::npos) throw std::runtime_error("no variable " + name + " in the model description");
  }
  const std::size_t begin = xml.find(key + "=\"", at);
  if (begin == std::string::npos) throw std::runtime_error("no " + key + " in the model description");
  const std::size_t value = begin + key.size() + 2;
  return xml.substr(value, xml.find('"', value) - value);
}

void log_to_stderr(fmi2ComponentEnvironment, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
  std::fprintf(stderr, "%s [%s, status %d]: ", instance, category, static_cast<int>(status));
  va_list arguments;
  va_start(arguments, message);
  std::vfprintf(stderr, message, arguments);
  va_end(arguments);
  std::fputc('\n', stderr);
}

void BM_EhssControllerUnitSample(benchmark::State& state) {
  backstep::scenarios::EhssControllerUnit unit(modular_at_5khz());
  const backstep::ehss::PhysicalState measured = backstep::ehss::PhysicalState::Zero();
  long k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(unit.sample(static_cast<double>(k) * unit.sample_period_s(), measured).applied_command_m);
    ++k;
  }
}
BENCHMARK(BM_EhssControllerUnitSample);

void BM_EhssControllerFmuStep(benchmark::State& state) {
  void* library = dlopen(BACKSTEP_CONTROLLER_FMU_LIBRARY, RTLD_NOW | RTLD_LOCAL);
  if (library == nullptr) {
    state.SkipWithError(dlerror());
    return;
  }
  std::ifstream file(BACKSTEP_CONTROLLER_FMU_DESCRIPTION);
  std::stringstream text;
  text << file.rdbuf();
  const std::string xml = text.str();
  auto symbol = [&](const char* name) { return dlsym(library, name); };
  auto instantiate = reinterpret_cast<fmi2InstantiateTYPE*>(symbol("fmi2Instantiate"));
  auto set_real = reinterpret_cast<fmi2SetRealTYPE*>(symbol("fmi2SetReal"));
  auto get_real = reinterpret_cast<fmi2GetRealTYPE*>(symbol("fmi2GetReal"));
  auto do_step = reinterpret_cast<fmi2DoStepTYPE*>(symbol("fmi2DoStep"));
  auto enter = reinterpret_cast<fmi2EnterInitializationModeTYPE*>(symbol("fmi2EnterInitializationMode"));
  auto leave = reinterpret_cast<fmi2ExitInitializationModeTYPE*>(symbol("fmi2ExitInitializationMode"));
  auto free_instance = reinterpret_cast<fmi2FreeInstanceTYPE*>(symbol("fmi2FreeInstance"));
  const fmi2CallbackFunctions callbacks{&log_to_stderr, nullptr, nullptr, nullptr, nullptr};
  const std::string guid = attribute(xml, "", "guid");
  fmi2Component c = instantiate("bench", fmi2CoSimulation, guid.c_str(), "", &callbacks, fmi2False, fmi2False);
  auto set_string = reinterpret_cast<fmi2SetStringTYPE*>(symbol("fmi2SetString"));
  const fmi2ValueReference design = std::stoul(attribute(xml, "controller.design", "valueReference"));
  const fmi2String modular = "modular";
  if (c == nullptr || enter(c) != fmi2OK || set_string(c, &design, 1, &modular) != fmi2OK || leave(c) != fmi2OK) {
    state.SkipWithError("the controller FMU did not instantiate");
    return;
  }
  fmi2ValueReference inputs[5];
  const char* names[5] = {"x_L_meas", "v_L_meas", "P_L_meas", "x_v_meas", "v_v_meas"};
  for (int i = 0; i < 5; ++i) inputs[i] = std::stoul(attribute(xml, names[i], "valueReference"));
  const fmi2ValueReference u_reference = std::stoul(attribute(xml, "u", "valueReference"));
  const double readings[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
  const double h = 1.0 / 5000.0;
  long k = 0;
  for (auto _ : state) {
    double u = 0.0;
    set_real(c, inputs, 5, readings);
    get_real(c, &u_reference, 1, &u);
    if (do_step(c, static_cast<double>(k) * h, h, fmi2True) != fmi2OK) {
      state.SkipWithError("fmi2DoStep failed");
      break;
    }
    benchmark::DoNotOptimize(u);
    ++k;
  }
  free_instance(c);
  dlclose(library);
}
BENCHMARK(BM_EhssControllerFmuStep);

}  // namespace

BENCHMARK_MAIN();
