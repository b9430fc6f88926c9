// An FMI 2.0 co-simulation slave as a C++ object: its variables (each with its getter and
// setter, so that the model description and the binary read one table) and its steps. The C
// entry points (fmi2_entry_points.cpp) dispatch to it, check the calling sequence, and turn
// every exception into fmi2Error with a message through the host's logger: no exception and
// no abort crosses into the host.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace backstep::fmi {

enum class Causality { parameter, input, output };
enum class VariableType { real, integer, boolean, string };

/// One model variable. Exactly the accessors of its type are set.
struct Variable {
  std::string name;
  std::string description;
  Causality causality = Causality::parameter;
  VariableType type = VariableType::real;
  std::function<double()> get_real;
  std::function<void(double)> set_real;
  std::function<int()> get_integer;
  std::function<void(int)> set_integer;
  int integer_min = 0, integer_max = 0;  ///< the range of an integer (the model description's)
  std::function<bool()> get_boolean;
  std::function<void(bool)> set_boolean;
  std::function<std::string()> get_string;
  std::function<void(const std::string&)> set_string;
};

/// What a model is, beside its variables.
struct ModelInfo {
  const char* model_identifier;  ///< the shared library's name and the model's
  const char* description;
  double default_step_s;  ///< the DefaultExperiment's stepSize
};

/// A slave's life: parameters (and inputs) set, initialize() once, then step() per
/// communication step. A throw from either fails the call with its message.
class Slave {
 public:
  virtual ~Slave() = default;
  const std::vector<Variable>& variables() const { return variables_; }
  /// Builds the model from the parameters; throws std::invalid_argument naming the bad one.
  virtual void initialize() = 0;
  /// From t to t + h; throws to fail the step (e.g. h is not the model's period).
  virtual void step(double t, double h) = 0;

 protected:
  std::vector<Variable> variables_;
};

/// Provided by each FMU: its description and a slave with every variable at its default.
const ModelInfo& model_info();
std::unique_ptr<Slave> make_slave();

/// The model's GUID: a hash of its identifier and of each variable's name, type, causality and
/// start value, so that a binary and a model description of different variables never match.
std::string model_guid(const ModelInfo& info, const Slave& defaults);
/// The modelDescription.xml of the model (FMI 2.0, co-simulation), from its defaults.
std::string model_description_xml(const ModelInfo& info, const Slave& defaults);

}  // namespace backstep::fmi
