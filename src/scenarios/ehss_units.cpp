// The controller and the rig of a sampled scenario as units of their own (ehss_units.hpp). Both
// are assembled by assemble_run, the controller's stack by with_sampled_stack, and the rig's
// pieces are integrated by SampledDataLoop's own PiecewiseIntegrator: a master stepping the two
// reproduces the loop's trajectory.
#include "backstep/scenarios/ehss_units.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/sim/command_hold.hpp"
#include "backstep/sim/sampled_loop.hpp"
#include "ehss_runner.hpp"
#include "ehss_sampled_stack.hpp"

namespace backstep::scenarios {

using ehss::ControllerModel;

namespace {

using runner::RunParts;

RunParts sampled_run_parts(const EhssScenario& s, const char* unit) {
  if (const auto problem = find_ehss_scenario_problem(s))
    throw std::invalid_argument(problem->field + ": " + problem->message);
  if (!s.sampling.sampled())
    throw std::invalid_argument(std::string("sampling.sample_rate_hz: the ") + unit +
                                " unit runs at a sample rate, and none is set");
  return runner::assemble_run(s);
}

// A sample time k·h as the sampled loop computes it.
double sample_time(long k, double h) { return static_cast<double>(k) * h; }

// One stack behind an interface, so that the unit's type does not depend on the design.
class AnyStack {
 public:
  virtual ~AnyStack() = default;
  virtual double sample(double t, const ControllerModel::State& measured) = 0;
  virtual void report_estimates(EhssControllerReport& report) const = 0;
};

template <class Dsp>
class StackOf final : public AnyStack {
 public:
  explicit StackOf(Dsp dsp) : dsp_(std::move(dsp)) {}
  double sample(double t, const ControllerModel::State& measured) override { return dsp_.sample(t, measured); }
  void report_estimates(EhssControllerReport& report) const override {
    for (int j = 0; j < 8; ++j) report.estimates[static_cast<std::size_t>(j)] = dsp_.theta_hat()(j);
    for (int k = 0; k < 3; ++k) report.estimates[static_cast<std::size_t>(8 + k)] = dsp_.rho_hat()(k);
    runner::write_identification(dsp_, report.identification.begin());
  }

 private:
  Dsp dsp_;
};

template <class Controller>
std::unique_ptr<AnyStack> make_stack(const RunParts& parts, const Controller& controller) {
  return runner::with_sampled_stack(parts, controller, [](auto dsp) -> std::unique_ptr<AnyStack> {
    return std::make_unique<StackOf<decltype(dsp)>>(std::move(dsp));
  });
}

}  // namespace

// ---- The controller ----

struct EhssControllerUnit::Stack {
  explicit Stack(RunParts run_parts)
      : parts(std::move(run_parts)),
        hold(parts.sampled->options.delay_samples, parts.sampled->options.command_limit,
             parts.sampled->options.initial_command) {
    if (parts.controller.path == ControllerPath::dual_numbers)
      dsp = make_stack(parts, EhssGenericController(parts.model, parts.reference, parts.controller.gains));
    else
      dsp = make_stack(parts, ehss::FastController(parts.model, parts.reference, parts.controller.gains));
    dsp->report_estimates(report);
  }
  RunParts parts;
  std::unique_ptr<AnyStack> dsp;
  sim::CommandHold hold;
  long next_sample = 0;
  EhssControllerReport report;
};

EhssControllerUnit::EhssControllerUnit(const EhssScenario& scenario) {
  if (scenario.controller_kind != EhssControllerKind::tuning_functions)
    throw std::invalid_argument("controller.kind: the controller unit runs a tuning-function design, not PID");
  RunParts parts = sampled_run_parts(scenario, "controller");
  if (parts.sampled->options.second_reading)
    throw std::invalid_argument(
        "controller.modular.identifier_reading: the controller unit reads one measurement per sample; "
        "\"separate\" (a second conversion for the identifier) is for ehss_sim's simulated loop");
  stack_ = std::make_unique<Stack>(std::move(parts));
}
EhssControllerUnit::~EhssControllerUnit() = default;

const EhssControllerReport& EhssControllerUnit::sample(double t, const ehss::PhysicalState& measured) {
  Stack& s = *stack_;
  const double h = s.parts.sampled->options.sample_period_s;
  const double t_k = sample_time(s.next_sample, h);
  if (!(std::abs(t - t_k) <= 1e-9 * h)) {
    std::ostringstream message;
    message << "the controller's next sample is at t = " << t_k << " s (sample " << s.next_sample
            << " of period " << h << " s), not at t = " << t << " s";
    throw std::runtime_error(message.str());
  }
  ehss::PhysicalState read = measured;
  for (int i = 0; i < 5; ++i)
    if (!s.parts.sampled->sensors()[static_cast<std::size_t>(i)]) read(i) = std::numeric_limits<double>::quiet_NaN();
  const ControllerModel& model = s.parts.model;
  const double computed = s.dsp->sample(t_k, model.to_model(read));
  s.hold.push(t_k, computed);
  ++s.next_sample;
  s.report.reference_m = s.parts.reference(t_k) * model.scaling().length_m;
  s.report.applied_command_m = model.spool_command_m(s.hold.applied());
  s.report.computed_command_m = model.spool_command_m(computed);
  s.dsp->report_estimates(s.report);
  return s.report;
}

const EhssControllerReport& EhssControllerUnit::report() const { return stack_->report; }
double EhssControllerUnit::sample_period_s() const { return stack_->parts.sampled->options.sample_period_s; }

// ---- The rig ----

struct EhssPlantUnit::Rig {
  // ẋ̄ = f(x̄, u) in the controller's per-unit coordinates, as EhssPlantField computes it, the
  // command in metres as the controller unit gives it.
  struct Field {
    const Rig* rig;
    template <class Y, class Ydot>
    bool operator()(double /*t*/, const Y& y, Ydot& ydot) const {
      const ControllerModel& model = rig->parts.model;
      ydot = model.to_model(rig->parts.rig.plant.derivative(model.to_physical(ControllerModel::State(y)),
                                                             rig->applied_command_m));
      return true;
    }
  };

  explicit Rig(RunParts run_parts)
      : parts(std::move(run_parts)),
        measurement(parts.sampled->measurement),
        x(parts.model.to_model(ehss::PhysicalState::Zero())),
        integrator(Field{this}, x, parts.sampled->options, parts.simulation.cvode) {
    take_sample();
  }
  Rig(const Rig&) = delete;
  Rig& operator=(const Rig&) = delete;

  double period() const { return parts.sampled->options.sample_period_s; }
  void take_sample() {
    state_si = parts.model.to_physical(x);
    measured_si = parts.model.to_physical(measurement.measure(x));
  }

  RunParts parts;
  sim::MeasurementModel<5> measurement;
  double applied_command_m = 0.0;
  ControllerModel::State x;
  ehss::PhysicalState state_si, measured_si;
  long sample = 0;  // the index of the sample at time_s()
  sim::PiecewiseIntegrator<5, Field> integrator;  // the sampled loop's, so that it steps as the loop does
};

EhssPlantUnit::EhssPlantUnit(const EhssScenario& scenario)
    : rig_(std::make_unique<Rig>(sampled_run_parts(scenario, "plant"))) {}
EhssPlantUnit::~EhssPlantUnit() = default;

void EhssPlantUnit::step(double applied_command_m) {
  Rig& r = *rig_;
  if (!std::isfinite(applied_command_m)) throw std::runtime_error("the spool command u is not finite");
  const double t_next = r.integrator.sample_time(r.sample + 1);
  r.applied_command_m = applied_command_m;
  ControllerModel::State x = r.x;
  r.integrator.begin_piece(r.sample, x);
  r.integrator.advance_to(t_next, x);
  if (!x.allFinite()) {
    std::ostringstream message;
    message << "the state became non-finite at t = " << t_next << " s";
    throw std::runtime_error(message.str());
  }
  r.x = x;
  ++r.sample;
  r.take_sample();
}

double EhssPlantUnit::time_s() const { return rig_->integrator.sample_time(rig_->sample); }
const ehss::PhysicalState& EhssPlantUnit::state() const { return rig_->state_si; }
const ehss::PhysicalState& EhssPlantUnit::measured() const { return rig_->measured_si; }
const std::array<bool, 5>& EhssPlantUnit::sensors() const { return rig_->parts.sampled->sensors(); }
double EhssPlantUnit::sample_period_s() const { return rig_->period(); }

}  // namespace backstep::scenarios
