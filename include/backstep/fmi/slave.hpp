// An FMI 2.0 co-simulation slave as a C++ object: its variables (each with its getter and
// setter, so that the model description and the binary read one table) and its steps. The C
// entry points (the installed fmi2_entry_points.cpp) dispatch to it, check the calling
// sequence, and turn every exception into fmi2Error with a message through the host's logger:
// no exception and no abort crosses into the host.
#pragma once

#include <cmath>
#include <functional>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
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
/// communication step. A throw from either fails the call with its message; a setter's throw
/// refuses the value, and the entry points prefix the message with the variable's name.
class Slave {
 public:
  virtual ~Slave() = default;
  const std::vector<Variable>& variables() const { return variables_; }
  /// Builds the model from the parameters; throws std::invalid_argument naming the bad one.
  virtual void initialize() = 0;
  /// From t to t + h; throws to fail the step (e.g. h is not the model's period).
  virtual void step(double t, double h) = 0;

 protected:
  void add_real(std::string name, std::string description, Causality causality, std::function<double()> get,
                std::function<void(double)> set) {
    Variable v;
    v.name = std::move(name);
    v.description = std::move(description);
    v.causality = causality;
    v.get_real = std::move(get);
    v.set_real = std::move(set);
    variables_.push_back(std::move(v));
  }
  /// A real input or parameter stored at `value`; a value that is not finite or not `allowed`
  /// is refused with "must be <rule>, got <value>".
  template <class Allowed>
  void add_checked_real(std::string name, std::string description, Causality causality, double* value,
                        Allowed allowed, std::string rule) {
    add_real(std::move(name), std::move(description), causality, [value] { return *value; },
             [value, allowed, rule](double x) {
               if (!std::isfinite(x) || !allowed(x)) {
                 std::ostringstream message;
                 message << "must be " << rule << ", got " << x;
                 throw std::invalid_argument(message.str());
               }
               *value = x;
             });
  }
  void add_finite_real(std::string name, std::string description, Causality causality, double* value) {
    add_checked_real(std::move(name), std::move(description), causality, value, [](double) { return true; },
                     "finite");
  }
  void add_real_input(std::string name, std::string description, double* value) {
    add_finite_real(std::move(name), std::move(description), Causality::input, value);
  }
  void add_real_output(std::string name, std::string description, std::function<double()> get) {
    add_real(std::move(name), std::move(description), Causality::output, std::move(get), nullptr);
  }

  std::vector<Variable> variables_;
};

/// The communication points t_k = k h of a sampled controller slave, and whether the sample of
/// the current point was taken: it samples once per point, when an output is first asked for
/// there or at the step (direct feedthrough, as a drive computes within its sample).
class CommunicationPoints {
 public:
  void restart() { *this = CommunicationPoints(); }
  double time_s(double period_s) const { return static_cast<double>(next_) * period_s; }
  /// Runs `sample` unless the sample of this point was taken.
  template <class Sample>
  void take_once(Sample&& sample) {
    if (taken_) return;
    sample();
    taken_ = true;
  }
  void advance() {
    ++next_;
    taken_ = false;
  }

 private:
  long next_ = 0;
  bool taken_ = false;
};

/// Throws std::invalid_argument unless the communication step h is the sample period (to 1e-9
/// of it) and t the expected communication point; `period_name` says where the period is set.
inline void check_sampled_step(double t, double h, double expected_t, double period_s, const std::string& period_name) {
  auto text = [](double value) {
    std::ostringstream out;
    out.precision(17);
    out << value << " s";
    return out.str();
  };
  if (!(std::abs(h - period_s) <= 1e-9 * period_s))
    throw std::invalid_argument("the communication step " + text(h) + " is not the sample period " + period_name +
                                " = " + text(period_s));
  if (!(std::abs(t - expected_t) <= 1e-9 * period_s))
    throw std::invalid_argument("the step starts at t = " + text(t) + ", not at the last communication point t = " +
                                text(expected_t));
}

/// Provided by each FMU: its description and a slave with every variable at its default.
const ModelInfo& model_info();
std::unique_ptr<Slave> make_slave();

/// The model's GUID: a hash of its identifier and of each variable's name, type, causality and
/// start value, so that a binary and a model description of different variables never match.
std::string model_guid(const ModelInfo& info, const Slave& defaults);
/// The modelDescription.xml of the model (FMI 2.0, co-simulation), from its defaults.
std::string model_description_xml(const ModelInfo& info, const Slave& defaults);

}  // namespace backstep::fmi
