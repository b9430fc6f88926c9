// backstep._core: the EHSS application (scenario runner, studies, parameter sets) for the
// Python package. The package's Python layer converts the argument types by the kinds of the
// scenario's fields (scenario_fields); the values are checked here by the library
// (ehss_scenario_from_options). Every simulation runs
// with the GIL released and touches no Python object until it has returned.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "backstep/ehss/parameters.hpp"
#include "backstep/scenarios/ehss_options.hpp"
#include "backstep/scenarios/ehss_scenario_file.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/scenarios/ehss_study.hpp"
#include "backstep/sim/trace.hpp"

namespace py = pybind11;
using namespace py::literals;
using namespace backstep::sim;
using namespace backstep::scenarios;

namespace {

// Asks a running simulation to stop at its next row (set from Python on KeyboardInterrupt,
// while the run holds no GIL).
class StopToken {
 public:
  void request() noexcept { requested_.store(true, std::memory_order_relaxed); }
  bool requested() const noexcept { return requested_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> requested_{false};
};

constexpr const char* kInterrupted = "interrupted (KeyboardInterrupt)";

// The trace by columns in C++ memory; each column becomes a NumPy array without a copy.
class ColumnTrace final : public TraceSink {
 public:
  ColumnTrace(std::size_t expected_rows, const StopToken* stop) : expected_rows_(expected_rows), stop_(stop) {}
  void header(const std::vector<std::string>& columns) override {
    names_ = columns;
    columns_.assign(columns.size(), {});
    for (auto& column : columns_) column.reserve(expected_rows_);
  }
  void row(const std::vector<double>& values) override {
    poll();
    if (values.size() != columns_.size()) throw std::logic_error("ColumnTrace: row width differs from header");
    for (std::size_t i = 0; i < values.size(); ++i) columns_[i].push_back(values[i]);
  }
  void poll() override {
    if (stop_ != nullptr && stop_->requested()) throw std::runtime_error(kInterrupted);
  }
  const std::vector<std::string>& names() const { return names_; }
  std::vector<std::vector<double>>& columns() { return columns_; }

 private:
  std::size_t expected_rows_;
  const StopToken* stop_;
  std::vector<std::string> names_;
  std::vector<std::vector<double>> columns_;
};

py::array_t<double> to_numpy(std::vector<double>&& values) {
  auto* owned = new std::vector<double>(std::move(values));
  py::capsule owner(owned, [](void* p) { delete static_cast<std::vector<double>*>(p); });
  return py::array_t<double>(static_cast<py::ssize_t>(owned->size()), owned->data(), owner);
}

py::object real_or_none(double value) { return std::isnan(value) ? py::object(py::none()) : py::object(py::float_(value)); }

// A struct's dict is one py::dict of keyword arguments ("key"_a = value), its keys in the order
// Python sees them.
py::dict statistics_dict(const CvodeStatistics& s) {
  return py::dict("steps"_a = s.steps, "rhs_evaluations"_a = s.rhs_evaluations,
                  "rhs_evaluations_for_jacobian"_a = s.rhs_evaluations_for_jacobian,
                  "jacobian_evaluations"_a = s.jacobian_evaluations, "linear_solver_setups"_a = s.linear_solver_setups,
                  "error_test_failures"_a = s.error_test_failures, "nonlinear_iterations"_a = s.nonlinear_iterations,
                  "nonlinear_convergence_failures"_a = s.nonlinear_convergence_failures,
                  "last_step_size_s"_a = s.last_step_size, "current_time_s"_a = s.current_time,
                  "last_order"_a = s.last_order, "restarts"_a = s.restarts);
}

py::dict metrics_dict(const EhssRunResult& r) {
  return py::dict("max_abs_error_m"_a = r.max_abs_error_m, "rms_error_m"_a = r.rms_error_m,
                  "final_abs_error_m"_a = r.final_abs_error_m, "peak_abs_u_m"_a = r.peak_abs_u_m,
                  "peak_abs_load_pressure_pa"_a = r.peak_abs_load_pressure_pa,
                  "settling_time_s"_a = real_or_none(r.settling_time_s),
                  "rms_error_after_2s_m"_a = real_or_none(r.rms_error_after_2s_m), "rows"_a = r.rows,
                  "wall_time_s"_a = r.wall_time_s, "generated_law"_a = r.generated_law);
}

py::dict modes_dict(const std::vector<EhssModeSample>& modes) {
  std::vector<double> t, fastest, damping, euler, sampled, re, im, growing;
  for (const auto& m : modes) {
    t.push_back(m.t);
    fastest.push_back(m.fastest_rad_s);
    damping.push_back(m.fastest_damping);
    euler.push_back(m.max_stable_period_s);
    sampled.push_back(m.sampled_max_stable_period_s);
    re.push_back(m.limiting_real);
    im.push_back(m.limiting_imag);
    growing.push_back(m.growing_modes);
  }
  py::dict d;  // the columns of ehss_sim --modes
  d["t"] = to_numpy(std::move(t));
  d["fastest_rad_s"] = to_numpy(std::move(fastest));
  d["fastest_damping"] = to_numpy(std::move(damping));
  d["euler_max_period_s"] = to_numpy(std::move(euler));
  d["limiting_re_rad_s"] = to_numpy(std::move(re));
  d["limiting_im_rad_s"] = to_numpy(std::move(im));
  d["growing_modes"] = to_numpy(std::move(growing));
  d["sampled_max_period_s"] = to_numpy(std::move(sampled));
  return d;
}

// The fields with a keyword, for the Python layer's conversions and its docstring: keyword,
// key, kind ("real", "reals", "integer", "boolean", "choice", "selection"), help, default (the
// flag's text; "default_sine" when the sine's differs), size, lo and hi, words.
py::list scenario_fields() {
  EhssScenario step = EhssScenario::defaults(EhssCase::step), sine = EhssScenario::defaults(EhssCase::sine);
  const std::vector<EhssField> fields = ehss_scenario_fields(step), sine_fields = ehss_scenario_fields(sine);
  py::list list;
  for (const EhssField& field : fields) {
    if (field.flag.empty()) continue;
    py::dict d;
    d["keyword"] = field.keyword();
    d["key"] = field.key;
    d["help"] = field.help;
    d["default"] = field.text();
    const std::string sine_default = find_ehss_field(sine_fields, field.key)->text();
    if (sine_default != field.text() && field.key != "reference.case") d["default_sine"] = sine_default;
    struct Kind {
      py::dict& d;
      void operator()(const EhssRealValue& r) const {
        static const char* const rules[] = {"any", "positive", "non_negative", "at_least_one", "fraction"};
        d["kind"] = r.is_array ? "reals" : "real";
        d["size"] = r.size;
        d["rule"] = rules[static_cast<int>(r.rule)];
      }
      void operator()(const EhssIntegerValue& i) const {
        d["kind"] = "integer";
        d["lo"] = i.lo;
        d["hi"] = i.hi;
      }
      void operator()(const EhssBooleanValue&) const { d["kind"] = "boolean"; }
      void operator()(const EhssChoiceValue& c) const {
        d["kind"] = "choice";
        d["words"] = c.words;
      }
      void operator()(const EhssSelectionValue& s) const {
        d["kind"] = "selection";
        d["words"] = std::vector<std::string>(s.names->begin(), s.names->end());
      }
    };
    std::visit(Kind{d}, field.value);
    list.append(d);
  }
  return list;
}

// One run: its trace, outcome, metrics and CVODE statistics.
py::dict run_simulation(const EhssRunOptions& options, const StopToken* stop) {
  const EhssScenario scenario = ehss_scenario_from_options(options);  // throws EhssOptionError
  const auto rows = static_cast<std::size_t>(scenario.simulation.interval_count() + 1.0);
  ColumnTrace trace(rows, stop);
  EhssRunResult result;
  {
    py::gil_scoped_release release;
    result = run_ehss_simulation(scenario, trace);
  }
  py::dict out;
  py::dict columns;
  for (std::size_t i = 0; i < trace.names().size(); ++i)
    columns[py::str(trace.names()[i])] = to_numpy(std::move(trace.columns()[i]));
  out["trace"] = columns;
  out["completed"] = result.outcome.completed;
  out["failure"] = result.outcome.failure;
  out["last_output_time_s"] = result.outcome.last_output_time;
  out["metrics"] = metrics_dict(result);
  out["statistics"] = statistics_dict(result.outcome.statistics);
  out["modes"] = options.modes ? py::object(modes_dict(result.modes)) : py::object(py::none());
  py::dict estimates;  // the modular design's identified parameters at the end
  for (const auto& e : result.estimates)
    estimates[py::str(e.name)] =
        py::dict("value"_a = e.value, "sd"_a = e.sd, "truth"_a = e.truth, "at_bound"_a = e.at_bound);
  out["estimates"] = estimates;
  return out;
}

const char* case_name(EhssCase c) { return c == EhssCase::step ? "step" : "sine"; }

py::dict parameters_dict(const backstep::ehss::PhysicalParameters& p) {
  return py::dict("ram_area_m2"_a = p.ram_area_m2, "total_volume_m3"_a = p.total_volume_m3,
                  "bulk_modulus_pa"_a = p.bulk_modulus_pa, "leakage_m3_per_s_pa"_a = p.leakage_m3_per_s_pa,
                  "flow_gain_m2_per_s_sqrt_pa"_a = p.flow_gain_m2_per_s_sqrt_pa,
                  "supply_pressure_pa"_a = p.supply_pressure_pa, "mass_kg"_a = p.mass_kg,
                  "valve_frequency_rad_s"_a = p.valve_frequency_rad_s, "valve_damping"_a = p.valve_damping,
                  "friction_position_n_per_m2"_a = p.friction_position_n_per_m2,
                  "friction_velocity_n_s2_per_m2"_a = p.friction_velocity_n_s2_per_m2);
}

// A study run as one table row: the columns of ehss_sim study's summary.csv (metrics at full
// precision, None where the CSV leaves a field empty) without wall_s, which is not
// reproducible; for a robustness draw its index and the plant's parameters ("plant_<name>").
py::dict row_of(const StudyRunResult& r) {
  const EhssScenario& s = r.run.scenario;
  const bool pid = r.run.controller == "pid";
  const bool ok = r.ok();
  auto metric = [ok](double value) { return ok ? real_or_none(value) : py::object(py::none()); };
  py::dict row;
  if (r.run.draw >= 0) row["draw"] = r.run.draw;
  row["case"] = case_name(s.reference_case);
  row["design"] = pid ? py::object(py::none()) : py::object(py::str(r.run.design));
  row["controller"] = r.run.controller;
  row["c"] = pid ? py::object(py::none()) : py::object(py::str(r.run.gains));
  row["gamma"] = pid ? py::object(py::none()) : py::object(py::float_(s.gamma));
  row["sample_rate_hz"] = s.sampling.sample_rate_hz;
  row["noise"] = s.sampling.noise;
  row["max_abs_e"] = metric(r.result.max_abs_error_m);
  row["rms_e"] = metric(r.result.rms_error_m);
  row["rms_e_after_2s"] = metric(r.result.rms_error_after_2s_m);
  row["final_abs_e"] = metric(r.result.final_abs_error_m);
  row["settling_time"] = metric(s.reference_case == EhssCase::step ? r.result.settling_time_s : NAN);
  row["peak_abs_u"] = metric(r.result.peak_abs_u_m);
  row["peak_abs_PL"] = metric(r.result.peak_abs_load_pressure_pa);
  row["steps"] = r.result.outcome.statistics.steps;
  row["group"] = r.run.group;
  row["run"] = r.run.name;
  row["status"] = ok ? "ok" : "failed";
  row["diverged_at_s"] = ok ? py::object(py::none()) : py::object(py::float_(r.result.outcome.last_output_time));
  row["failure"] = ok ? py::object(py::none()) : py::object(py::str(r.error));
  if (r.run.draw >= 0)
    for (const auto& item : parameters_dict(s.plant_parameters))
      row[py::str("plant_" + item.first.cast<std::string>())] = item.second;
  return row;
}

std::vector<StudyRunResult> run_all(const std::vector<StudyRun>& runs, int jobs) {
  py::gil_scoped_release release;
  return run_study_runs(runs, {}, jobs, nullptr);
}

py::list rows_of(const std::vector<StudyRunResult>& results) {
  py::list rows;
  for (const auto& r : results) rows.append(row_of(r));
  return rows;
}

// The runs of robustness draw `draw` alone: the plant comes from seed + draw, so the same draw
// gives the same runs whichever draws are run with it, wherever.
py::list robustness_draw(int draw, std::uint64_t seed, double spread, bool sampled) {
  if (draw < 0) throw py::value_error("draw: must be >= 0, got " + std::to_string(draw));
  if (!(spread >= 0.0 && spread < 1.0)) throw py::value_error("spread: must be from 0 to below 1");
  std::vector<StudyRun> runs;
  for (StudyRun& run : robustness_runs(draw + 1, seed, spread, sampled ? draw + 1 : 0))
    if (run.draw == draw) runs.push_back(std::move(run));
  return rows_of(run_all(runs, 1));
}

std::vector<StudyRun> without_traces(std::vector<StudyRun> runs) {
  for (StudyRun& run : runs) run.keep_trace = false;
  return runs;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "backstep's EHSS application, compiled (use the backstep package, not this module)";
  m.attr("__version__") = BACKSTEP_VERSION;
  // The integer ranges the Python layer converts into (the library checks them again), and the
  // run limits' defaults, ehss_sim's.
  m.attr("MAX_ROWS_LIMIT") = kMaxRowsLimit;
  m.attr("MAX_SAMPLES_LIMIT") = kMaxSamplesLimit;
  m.attr("DEFAULT_MAX_ROWS") = kDefaultMaxRows;
  m.attr("DEFAULT_MAX_SAMPLES") = kDefaultMaxSamples;

  // An option the library refused: args = (option name as ehss_sim spells it, message).
  static PyObject* option_error = PyErr_NewException("backstep._core.OptionError", PyExc_ValueError, nullptr);
  m.attr("OptionError") = py::handle(option_error);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const EhssOptionError& e) {
      PyErr_SetObject(option_error, py::make_tuple(e.option(), std::string(e.what())).ptr());
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<EhssRunOptions>(m, "RunOptions", "One EHSS run's options: the fields given, by keyword, and limits")
      .def(py::init<>())
      .def_readwrite("fields", &EhssRunOptions::fields)
      .def_readwrite("max_rows", &EhssRunOptions::max_rows)
      .def_readwrite("max_samples", &EhssRunOptions::max_samples)
      .def_readwrite("modes", &EhssRunOptions::modes);
  m.def(
      "scenario_toml",
      [](const EhssRunOptions& options) {
        std::ostringstream text;
        write_ehss_scenario(text, ehss_scenario_from_options(options));
        return text.str();
      },
      py::arg("options"), "The scenario of these options as the commented TOML file ehss_sim --print-scenario writes");
  m.def("scenario_fields", &scenario_fields,
        "The scenario fields a keyword sets (the schema's): keyword, key, kind, help, defaults, ranges");

  py::class_<StopToken>(m, "StopToken", "Stops a running simulate() at its next row")
      .def(py::init<>())
      .def("request", &StopToken::request)
      .def_property_readonly("requested", &StopToken::requested);
  m.def("simulate", &run_simulation, py::arg("options"), py::arg("stop") = nullptr,
        "Run one EHSS scenario (GIL released); returns trace columns, outcome, metrics, CVODE statistics");
  m.def("robustness_draw", &robustness_draw, py::arg("draw"), py::arg("seed"), py::arg("spread"),
        py::arg("sampled"), "The summary rows of one robustness draw's runs (run one after the other)");
  m.def(
      "design_study",
      [](int jobs) { return rows_of(run_all(without_traces(design_study_runs()), jobs)); },
      py::arg("jobs"), "The summary rows of the design-parameter study and baselines (16 runs)");
  m.def(
      "sampled_study",
      [](bool long_study, int jobs) { return rows_of(run_all(without_traces(sampled_study_runs(long_study)), jobs)); },
      py::arg("long_study"), py::arg("jobs"), "The summary rows of the sampled-data study");
  m.def("hardware_threads", [] { return std::max(1u, std::thread::hardware_concurrency()); });
  m.def("parameter_sets", [] {
    const auto table = backstep::ehss::PhysicalParameters::thesis_table_4_2();
    const backstep::ehss::Scaling scaling;
    return py::dict("table_4_2"_a = parameters_dict(table), "nominal"_a = parameters_dict(table.nominal()),
                    "scaling"_a = py::dict("length_m"_a = scaling.length_m, "spool_m"_a = scaling.spool_m,
                                           "rate_rad_s"_a = scaling.rate_rad_s));
  });
}
