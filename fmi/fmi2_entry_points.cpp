// The FMI 2.0 co-simulation C interface over a backstep::fmi::Slave (backstep/fmi/slave.hpp). Each call
// checks the instance and the phase it may be made in, runs the slave inside a try block, and
// reports a failure through the host's logger with the status it returns; the unsupported
// optional capabilities (FMU state, derivatives, asynchronous steps) answer fmi2Error.
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include "fmi2Functions.h"
#include "backstep/fmi/slave.hpp"

namespace {

using backstep::fmi::Causality;
using backstep::fmi::Slave;
using backstep::fmi::Variable;
using backstep::fmi::VariableType;

enum class Phase { instantiated, initialization, stepping, terminated, failed };

struct Instance {
  std::string name;
  fmi2CallbackFunctions callbacks{};
  bool logging_on = false;
  std::unique_ptr<Slave> slave;
  Phase phase = Phase::instantiated;
  double time_s = 0.0;
  std::vector<std::string> strings;  // what fmi2GetString returned, alive until the next call

  void log(fmi2Status status, const char* category, const std::string& message) const {
    if (callbacks.logger != nullptr && (logging_on || status != fmi2OK))
      callbacks.logger(callbacks.componentEnvironment, name.c_str(), status, category, "%s", message.c_str());
  }
  fmi2Status fail(const std::string& message, fmi2Status status = fmi2Error) {
    log(status, "logStatusError", message);
    if (status == fmi2Fatal) phase = Phase::failed;
    return status;
  }
};

Instance* instance_of(fmi2Component c) { return static_cast<Instance*>(c); }

const char* phase_name(Phase phase) {
  switch (phase) {
    case Phase::instantiated: return "instantiated";
    case Phase::initialization: return "initialization mode";
    case Phase::stepping: return "step mode";
    case Phase::terminated: return "terminated";
    case Phase::failed: return "failed";
  }
  return "?";
}

// Runs `body` (returning fmi2Status) for a live instance in one of `allowed` phases.
template <class Body>
fmi2Status guarded(fmi2Component c, const char* function, std::initializer_list<Phase> allowed, Body&& body) {
  Instance* instance = instance_of(c);
  if (instance == nullptr) return fmi2Error;
  bool ok = false;
  for (Phase phase : allowed) ok = ok || phase == instance->phase;
  if (!ok)
    return instance->fail(std::string(function) + " may not be called in " + phase_name(instance->phase));
  try {
    return body(*instance);
  } catch (const std::bad_alloc&) {
    return instance->fail(std::string(function) + ": out of memory", fmi2Fatal);
  } catch (const std::exception& e) {
    return instance->fail(std::string(function) + ": " + e.what());
  } catch (...) {
    return instance->fail(std::string(function) + ": an unknown error", fmi2Fatal);
  }
}

constexpr std::initializer_list<Phase> kAnyLivePhase = {Phase::instantiated, Phase::initialization, Phase::stepping,
                                                        Phase::terminated};

// The variable `vr` of the type asked for.
const Variable& variable(const Instance& instance, fmi2ValueReference vr, VariableType type) {
  const std::vector<Variable>& variables = instance.slave->variables();
  if (vr >= variables.size())
    throw std::invalid_argument("no variable has the value reference " + std::to_string(vr));
  const Variable& v = variables[vr];
  if (v.type != type) throw std::invalid_argument("the variable " + v.name + " is not of the type asked for");
  return v;
}

// A parameter may be set before initialization, an input at any time until termination.
void check_settable(const Instance& instance, const Variable& v) {
  if (v.causality == Causality::output) throw std::invalid_argument("the output " + v.name + " cannot be set");
  if (v.causality == Causality::parameter && instance.phase == Phase::stepping)
    throw std::invalid_argument("the parameter " + v.name + " is fixed once initialized");
}

template <class T, class Get>
fmi2Status get_values(fmi2Component c, const char* function, const fmi2ValueReference vr[], size_t nvr, T value[],
                      VariableType type, Get get) {
  return guarded(c, function, kAnyLivePhase, [&](Instance& instance) {
    if (nvr > 0 && (vr == nullptr || value == nullptr)) throw std::invalid_argument("null array");
    for (size_t i = 0; i < nvr; ++i) value[i] = get(variable(instance, vr[i], type));
    return fmi2OK;
  });
}

template <class T, class Set>
fmi2Status set_values(fmi2Component c, const char* function, const fmi2ValueReference vr[], size_t nvr,
                      const T value[], VariableType type, Set set) {
  return guarded(c, function, {Phase::instantiated, Phase::initialization, Phase::stepping}, [&](Instance& instance) {
    if (nvr > 0 && (vr == nullptr || value == nullptr)) throw std::invalid_argument("null array");
    for (size_t i = 0; i < nvr; ++i) {
      const Variable& v = variable(instance, vr[i], type);
      check_settable(instance, v);
      try {
        set(v, value[i]);
      } catch (const std::exception& e) {
        throw std::invalid_argument(v.name + ": " + e.what());
      }
    }
    return fmi2OK;
  });
}

fmi2Status unsupported(fmi2Component c, const char* function) {
  Instance* instance = instance_of(c);
  if (instance == nullptr) return fmi2Error;
  return instance->fail(std::string(function) + " is not supported by this FMU (its capability flags say so)");
}

}  // namespace

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instance_name, fmi2Type type, fmi2String guid, fmi2String /*resources*/,
                              const fmi2CallbackFunctions* functions, fmi2Boolean /*visible*/,
                              fmi2Boolean logging_on) {
  const auto refuse = [&](const std::string& message) -> fmi2Component {
    if (functions != nullptr && functions->logger != nullptr)
      functions->logger(functions->componentEnvironment, instance_name != nullptr ? instance_name : "", fmi2Error,
                        "logStatusError", "%s", message.c_str());
    return nullptr;
  };
  const backstep::fmi::ModelInfo& info = backstep::fmi::model_info();
  if (type != fmi2CoSimulation) return refuse(std::string(info.model_identifier) + " is a co-simulation FMU only");
  try {
    auto instance = std::make_unique<Instance>();
    instance->name = instance_name != nullptr ? instance_name : "";
    if (functions != nullptr) instance->callbacks = *functions;
    instance->logging_on = logging_on != fmi2False;
    instance->slave = backstep::fmi::make_slave();
    const std::string expected = backstep::fmi::model_guid(info, *instance->slave);
    if (guid == nullptr || expected != guid)
      return refuse(std::string("the GUID given is not this binary's ") + expected + " (" + info.model_identifier +
                    "): the model description and the binary are of different builds");
    return instance.release();
  } catch (const std::exception& e) {
    return refuse(std::string("fmi2Instantiate: ") + e.what());
  }
}

void fmi2FreeInstance(fmi2Component c) { delete instance_of(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean logging_on, size_t, const fmi2String[]) {
  return guarded(c, "fmi2SetDebugLogging", kAnyLivePhase, [&](Instance& instance) {
    instance.logging_on = logging_on != fmi2False;
    return fmi2OK;
  });
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real start_time, fmi2Boolean,
                               fmi2Real) {
  return guarded(c, "fmi2SetupExperiment", {Phase::instantiated}, [&](Instance& instance) {
    if (start_time != 0.0) throw std::invalid_argument("the start time must be 0 (the scenario starts at rest at t = 0)");
    instance.time_s = start_time;
    return fmi2OK;
  });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2EnterInitializationMode", {Phase::instantiated}, [&](Instance& instance) {
    instance.phase = Phase::initialization;
    return fmi2OK;
  });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2ExitInitializationMode", {Phase::initialization}, [&](Instance& instance) {
    instance.slave->initialize();
    instance.phase = Phase::stepping;
    return fmi2OK;
  });
}

fmi2Status fmi2Terminate(fmi2Component c) {
  return guarded(c, "fmi2Terminate", {Phase::stepping, Phase::initialization}, [&](Instance& instance) {
    instance.phase = Phase::terminated;
    return fmi2OK;
  });
}

fmi2Status fmi2Reset(fmi2Component c) {
  return guarded(c, "fmi2Reset", kAnyLivePhase, [&](Instance& instance) {
    instance.slave = backstep::fmi::make_slave();
    instance.phase = Phase::instantiated;
    instance.time_s = 0.0;
    return fmi2OK;
  });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
  return get_values(c, "fmi2GetReal", vr, nvr, value, VariableType::real, [](const Variable& v) { return v.get_real(); });
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
  return get_values(c, "fmi2GetInteger", vr, nvr, value, VariableType::integer,
                    [](const Variable& v) { return v.get_integer(); });
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
  return get_values(c, "fmi2GetBoolean", vr, nvr, value, VariableType::boolean,
                    [](const Variable& v) { return v.get_boolean() ? fmi2True : fmi2False; });
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
  Instance* instance = instance_of(c);
  if (instance != nullptr) instance->strings.assign(nvr, std::string());
  size_t i = 0;
  return get_values(c, "fmi2GetString", vr, nvr, value, VariableType::string, [&](const Variable& v) {
    std::string& kept = instance->strings[i++];
    kept = v.get_string();
    return kept.c_str();
  });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
  return set_values(c, "fmi2SetReal", vr, nvr, value, VariableType::real,
                    [](const Variable& v, double x) { v.set_real(x); });
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
  return set_values(c, "fmi2SetInteger", vr, nvr, value, VariableType::integer,
                    [](const Variable& v, int x) { v.set_integer(x); });
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
  return set_values(c, "fmi2SetBoolean", vr, nvr, value, VariableType::boolean,
                    [](const Variable& v, fmi2Boolean x) { v.set_boolean(x != fmi2False); });
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
  return set_values(c, "fmi2SetString", vr, nvr, value, VariableType::string, [](const Variable& v, fmi2String x) {
    if (x == nullptr) throw std::invalid_argument("a null string");
    v.set_string(x);
  });
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean) {
  return guarded(c, "fmi2DoStep", {Phase::stepping}, [&](Instance& instance) {
    instance.slave->step(t, h);
    instance.time_s = t + h;
    return fmi2OK;
  });
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind, fmi2Status*) {
  return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real* value) {
  return guarded(c, "fmi2GetRealStatus", kAnyLivePhase, [&](Instance& instance) {
    if (kind != fmi2LastSuccessfulTime || value == nullptr)
      throw std::invalid_argument("only fmi2LastSuccessfulTime is a real status");
    *value = instance.time_s;
    return fmi2OK;
  });
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind, fmi2Integer*) {
  return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind, fmi2Boolean*) {
  return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind, fmi2String*) {
  return unsupported(c, "fmi2GetStringStatus");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate*) { return unsupported(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate) { return unsupported(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate*) { return unsupported(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate, size_t*) {
  return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate, fmi2Byte[], size_t) {
  return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte[], size_t, fmi2FMUstate*) {
  return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference[], size_t,
                                        const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[]) {
  return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                       const fmi2Real[]) {
  return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                        fmi2Real[]) {
  return unsupported(c, "fmi2GetRealOutputDerivatives");
}

}  // extern "C"
