#include "backstep/scenarios/ehss_study.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <tuple>

#include "backstep/sim/metrics.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::scenarios {
namespace {

const char* case_name(EhssCase c) { return c == EhssCase::step ? "step" : "sine"; }

std::string format_number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", value);
  return text;
}

StudyRun make_run(EhssCase reference_case, const std::string& group, const std::string& controller,
                  const std::array<double, 5>& c, double gamma, const std::string& suffix = "") {
  StudyRun run;
  run.group = group;
  run.controller = controller;
  run.scenario = EhssScenario::defaults(reference_case);
  run.scenario.c = c;
  run.scenario.gamma = gamma;
  if (controller == "pid") run.scenario.controller_kind = EhssControllerKind::pid;
  const bool uniform = c[0] == c[1] && c[1] == c[2] && c[2] == c[3] && c[3] == c[4];
  run.gains = uniform ? format_number(c[0]) : "100,100,50,50,50";
  std::string name = std::string(case_name(reference_case)) + "_" + controller;
  if (controller != "pid") name += "_c" + (uniform ? format_number(c[0]) : std::string("thesis"));
  if (controller == "adaptive") name += "_gamma" + format_number(gamma);
  run.name = name + suffix;
  if (controller == "pid") run.gains = "";
  return run;
}

constexpr std::array<double, 5> kThesisGains{100, 100, 50, 50, 50};
std::array<double, 5> uniform_gains(double c) { return {c, c, c, c, c}; }

// A run of the thesis design, the robust or the modular one (its name says which), or of PID.
StudyRun make_design_run(EhssCase c, const std::string& group, const std::string& controller,
                         EhssDesign design, const std::string& suffix) {
  const double gamma = controller == "adaptive" ? 1.0 : 0.0;
  const bool named = design != EhssDesign::thesis && controller != "pid";
  const std::string name = design == EhssDesign::robust ? "robust" : "modular";
  StudyRun run = make_run(c, group, controller, kThesisGains, gamma, (named ? "_" + name : "") + suffix);
  if (named) {
    run.design = name;
    run.scenario.design = design;
  }
  return run;
}

std::string rate_label(double rate_hz) {
  return rate_hz == 0.0 ? std::string("continuous") : format_number(rate_hz / 1e3) + "kHz";
}

// Every physical parameter of Table 4.2 scaled by its own factor in [1 - spread, 1 + spread].
ehss::PhysicalParameters perturbed(std::mt19937_64& rng, double spread) {
  std::uniform_real_distribution<double> factor(1.0 - spread, 1.0 + spread);
  ehss::PhysicalParameters p = ehss::PhysicalParameters::thesis_table_4_2();
  for (double* value : {&p.ram_area_m2, &p.total_volume_m3, &p.bulk_modulus_pa, &p.leakage_m3_per_s_pa,
                        &p.flow_gain_m2_per_s_sqrt_pa, &p.supply_pressure_pa, &p.mass_kg,
                        &p.valve_frequency_rad_s, &p.valve_damping, &p.friction_position_n_per_m2,
                        &p.friction_velocity_n_s2_per_m2})
    *value *= factor(rng);
  return p;
}

// A sink for runs whose trace is not kept; it stops like a CsvTraceFile on a signal.
class DiscardTrace final : public sim::TraceSink {
 public:
  void header(const std::vector<std::string>&) override {}
  void row(const std::vector<double>&) override {
    if (const int signal_number = sim::stop_signal()) throw sim::StopRequested(signal_number);
  }
};

StudyRunResult execute(const StudyRun& run, const std::filesystem::path& out_dir) {
  StudyRunResult r;
  r.run = run;
  try {
    if (!run.keep_trace) {
      DiscardTrace sink;
      r.result = run_ehss_simulation(run.scenario, sink);
    } else {
      sim::CsvTraceFile file(out_dir / (run.name + ".csv"));
      std::string failure;
      try {
        r.result = run_ehss_simulation(run.scenario, file);
        if (!r.result.outcome.completed) failure = r.result.outcome.failure;
        else if (const int signal_number = sim::stop_signal()) failure = sim::StopRequested(signal_number).what();
        else file.commit();
      } catch (const std::invalid_argument&) {
        throw;  // a bad scenario: nothing worth keeping
      } catch (const std::exception& e) {
        failure = e.what();  // the header or the final write out failed
      }
      if (!failure.empty()) {
        r.error = failure;
        if (!file.finished()) file.keep_as_partial(failure);
      }
    }
    if (r.error.empty() && !r.result.outcome.completed) r.error = r.result.outcome.failure;
  } catch (const std::exception& e) {
    if (r.error.empty()) r.error = e.what();
    else r.error += std::string("; ") + e.what();
  }
  return r;
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char ch : text) {
    if (ch == '"') quoted += '"';
    quoted += ch == '\n' ? ' ' : ch;
  }
  return quoted + "\"";
}

std::string metric(const StudyRunResult& r, double value) {
  if (!r.ok() || std::isnan(value)) return "";
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", value);
  return text;
}

}  // namespace

std::vector<StudyRun> design_study_runs() {
  std::vector<StudyRun> runs;
  for (EhssCase c : {EhssCase::step, EhssCase::sine}) {
    for (double gain : {1.0, 10.0, 100.0}) runs.push_back(make_run(c, "gains", "adaptive", uniform_gains(gain), 1.0));
    for (double gamma : {0.1, 0.5}) runs.push_back(make_run(c, "adaptation", "adaptive", uniform_gains(10.0), gamma));
    runs.push_back(make_run(c, "thesis", "adaptive", kThesisGains, 1.0));
    runs.push_back(make_run(c, "baseline", "non-adaptive", kThesisGains, 0.0));
    runs.push_back(make_run(c, "baseline", "pid", kThesisGains, 0.0));
  }
  return runs;
}

std::vector<StudyRun> robustness_runs(int draws, std::uint64_t seed, double spread, int sampled_draws) {
  std::vector<StudyRun> runs;
  for (int draw = 0; draw < draws; ++draw) {
    // One engine per draw: the same plants whatever the number of threads.
    std::mt19937_64 rng(seed + static_cast<std::uint64_t>(draw));
    const ehss::PhysicalParameters plant = perturbed(rng, spread);
    char suffix[32];
    std::snprintf(suffix, sizeof suffix, "_draw%03d", draw);
    for (EhssCase c : {EhssCase::step, EhssCase::sine}) {
      for (const char* controller : {"adaptive", "non-adaptive", "pid"}) {
        const double gamma = std::string(controller) == "adaptive" ? 1.0 : 0.0;
        StudyRun run = make_run(c, "robustness", controller, kThesisGains, gamma, suffix);
        run.scenario.plant_parameters = plant;
        run.keep_trace = false;
        run.draw = draw;
        runs.push_back(run);
      }
      if (draw < sampled_draws) {
        // The robust design in continuous time on the same plants: tells a failure of the
        // design on the plant from one of sampling or noise.
        StudyRun run = make_design_run(c, "robustness", "adaptive", EhssDesign::robust, std::string("_continuous") + suffix);
        run.scenario.plant_parameters = plant;
        run.keep_trace = false;
        run.draw = draw;
        runs.push_back(run);
      }
      // As a drive runs them: sampled at 5 kHz with the default sensor noise.
      const std::pair<const char*, EhssDesign> sampled_settings[] = {
          {"adaptive", EhssDesign::robust}, {"adaptive", EhssDesign::modular}, {"pid", EhssDesign::thesis}};
      for (const auto& [controller, design] : sampled_settings) {
        if (draw >= sampled_draws) break;
        StudyRun run = make_design_run(c, "robustness", controller, design, std::string("_5kHz_noise") + suffix);
        run.scenario.plant_parameters = plant;
        run.scenario.sampling.sample_rate_hz = 5e3;
        run.scenario.sampling.noise = true;
        run.scenario.sampling.seed = static_cast<std::uint64_t>(draw) + 1;
        run.keep_trace = false;
        run.draw = draw;
        runs.push_back(run);
      }
    }
  }
  return runs;
}

std::vector<StudyRun> rig_study_runs(int draws, std::uint64_t seed, double spread) {
  std::vector<StudyRun> runs;
  // The modular design adapting, frozen and as the oracle, and PID, as a drive runs them.
  auto drive_run = [](EhssCase c, const std::string& group, const std::string& setting, double rate_hz,
                      const std::string& suffix) {
    const bool pid = setting == "pid";
    StudyRun run = make_design_run(c, group, pid ? "pid" : setting == "adaptive" ? "adaptive" : "non-adaptive",
                                   pid ? EhssDesign::thesis : EhssDesign::modular, suffix);
    if (setting == "oracle") {
      run.controller = "oracle";
      run.scenario.gamma = 1.0;
      run.scenario.estimates = EhssEstimates::truth;
      run.name += "_oracle";
    }
    run.scenario.sampling.sample_rate_hz = rate_hz;
    run.scenario.sampling.noise = true;
    run.keep_trace = false;
    return run;
  };
  for (int draw = 0; draw < draws; ++draw) {
    std::mt19937_64 rng(seed + static_cast<std::uint64_t>(draw));  // the robustness study's plants
    const ehss::PhysicalParameters plant = perturbed(rng, spread);
    for (EhssCase c : {EhssCase::step, EhssCase::sine})
      for (double rate : {5e3, 2e3})
        for (const char* setting : {"adaptive", "non-adaptive", "oracle", "pid"}) {
          char suffix[48];
          std::snprintf(suffix, sizeof suffix, "_rig_%gkHz_draw%03d", rate / 1e3, draw);
          StudyRun run = drive_run(c, "rig", setting, rate, suffix);
          run.scenario.plant_parameters = plant;
          run.scenario.sampling.seed = static_cast<std::uint64_t>(draw) + 1;
          run.draw = draw;
          runs.push_back(run);
        }
  }
  const std::pair<const char*, std::array<bool, 5>> sensor_sets[] = {
      {"all", kEveryEhssSensor}, {"x_L P_L x_v", {true, false, true, true, false}}, {"x_L P_L", {true, false, true, false, false}}};
  for (EhssCase c : {EhssCase::step, EhssCase::sine})
    for (double rate : {1e3, 2e3, 5e3, 10e3})
      for (const auto& [label, sensors] : sensor_sets)
        for (const char* setting : {"adaptive", "robust", "pid"}) {
          if (std::string(setting) == "adaptive" && !sensors[3]) continue;  // the identifier needs x_v
          char suffix[64];
          std::string name = label;
          std::replace(name.begin(), name.end(), ' ', '_');
          std::snprintf(suffix, sizeof suffix, "_sensors_%s_%gkHz", name.c_str(), rate / 1e3);
          StudyRun run = std::string(setting) == "robust"
                             ? make_design_run(c, "sensors", "adaptive", EhssDesign::robust, suffix)
                             : drive_run(c, "sensors", setting, rate, suffix);
          run.scenario.sampling.sample_rate_hz = rate;
          run.scenario.sampling.noise = true;
          run.scenario.sampling.seed = 1;
          run.scenario.sampling.sensors = sensors;
          run.gains = label;  // the sensor set, for the table (no commas: a CSV field)
          run.keep_trace = false;
          runs.push_back(run);
        }
  return runs;
}

std::vector<double> sampled_study_rates_hz(bool long_study) {
  if (long_study) return {0.0, 1e3, 2e3, 5e3, 10e3, 20e3, 50e3, 100e3};
  return {0.0, 1e3, 5e3, 20e3};
}

std::vector<StudyRun> sampled_study_runs(bool long_study) {
  std::vector<StudyRun> runs;
  for (EhssCase c : {EhssCase::step, EhssCase::sine}) {
    for (EhssDesign design : {EhssDesign::thesis, EhssDesign::robust, EhssDesign::modular}) {
      for (const char* controller : {"adaptive", "non-adaptive", "pid"}) {
        if (design != EhssDesign::thesis && std::string(controller) == "pid") continue;
        for (double rate : sampled_study_rates_hz(long_study)) {
          if (design == EhssDesign::modular && rate == 0.0) continue;  // its identifier is discrete
          for (bool noise : {false, true}) {
            if (rate == 0.0 && noise) continue;  // the continuous controller reads the exact state
            StudyRun run = make_design_run(c, "sampled", controller, design,
                                           "_" + rate_label(rate) + (noise ? "_noise" : "_exact"));
            run.scenario.sampling.sample_rate_hz = rate;
            run.scenario.sampling.noise = noise;
            run.scenario.sampling.seed = 1;
            run.keep_trace = rate == 5e3;
            runs.push_back(run);
          }
        }
      }
    }
  }
  return runs;
}

std::vector<double> noise_scales() { return {0.0, 0.1, 0.3, 1.0, 3.0}; }
constexpr const char* kSensorNames[5] = {"x_L", "v_L", "P_L", "x_v", "v_v"};

// The sensor a one-channel noise run keeps noisy, or -1 for a run with every channel's.
int single_noisy_sensor(const EhssSampling& s) {
  int noisy = -1, count = 0;
  for (int i = 0; i < 5; ++i)
    if (s.noise_channel_scale[i] != 0.0) { noisy = i; ++count; }
  return count == 1 ? noisy : -1;
}

std::vector<StudyRun> noise_scale_runs() {
  std::vector<StudyRun> runs;
  for (EhssCase c : {EhssCase::step, EhssCase::sine}) {
    for (EhssDesign design : {EhssDesign::robust, EhssDesign::modular}) {
      for (const char* controller : {"adaptive", "non-adaptive"}) {
        for (double scale : noise_scales()) {
          StudyRun run = make_design_run(c, "noise", controller, design, "_5kHz_sigma" + format_number(scale));
          run.scenario.sampling.sample_rate_hz = 5e3;
          run.scenario.sampling.noise = scale > 0.0;
          run.scenario.sampling.noise_scale = scale > 0.0 ? scale : 1.0;
          run.scenario.sampling.seed = 1;
          run.keep_trace = false;
          runs.push_back(run);
        }
        // The default σ on one sensor at a time (same seed, so each channel's noise is the
        // sample for sample the same as in the σ × 1 run).
        for (int channel = 0; channel < 5; ++channel) {
          StudyRun run = make_design_run(c, "noise", controller, design,
                                         std::string("_5kHz_") + kSensorNames[channel] + "_only");
          run.scenario.sampling.sample_rate_hz = 5e3;
          run.scenario.sampling.noise = true;
          run.scenario.sampling.noise_channel_scale.fill(0.0);
          run.scenario.sampling.noise_channel_scale[channel] = 1.0;
          run.scenario.sampling.seed = 1;
          run.keep_trace = false;
          runs.push_back(run);
        }
      }
    }
  }
  return runs;
}

std::vector<StudyRunResult> run_study_runs(
    const std::vector<StudyRun>& runs, const std::filesystem::path& out_dir, int jobs,
    const std::function<void(int, int, double, const std::string&)>& progress) {
  std::vector<StudyRunResult> results(runs.size());
  std::atomic<std::size_t> next{0};
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  const auto started = std::chrono::steady_clock::now();
  auto worker = [&] {
    // After a signal no new run starts; the running ones stop at their next row.
    for (std::size_t i = next++; i < runs.size() && sim::stop_signal() == 0; i = next++) {
      results[i] = execute(runs[i], out_dir);
      const int finished = ++done;
      const double elapsed =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      std::lock_guard<std::mutex> lock(progress_mutex);
      if (progress) progress(finished, static_cast<int>(runs.size()), elapsed, runs[i].name);
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < std::max(1, jobs); ++j) {
    try {
      threads.emplace_back(worker);
    } catch (const std::system_error&) {
      // The system gave fewer threads than asked: the ones running do all the work. (Leaving
      // here with joinable threads would terminate the process.)
      if (threads.empty()) throw;
      break;
    }
  }
  for (auto& thread : threads) thread.join();
  return results;
}

void write_summary_csv(const std::vector<StudyRunResult>& results, const std::filesystem::path& path) {
  std::ostringstream out;
  out << "case,design,controller,c,gamma,sample_rate_hz,noise,max_abs_e,rms_e,rms_e_after_2s,final_abs_e,"
         "settling_time,peak_abs_u,peak_abs_PL,steps,wall_s,group,run,status,diverged_at_s,failure\n";
  for (const StudyRunResult& r : results) {
    const EhssScenario& s = r.run.scenario;
    const bool pid = r.run.controller == "pid";
    out << case_name(s.reference_case) << ',' << (pid ? "" : r.run.design) << ',' << r.run.controller << ','
        << csv_field(r.run.gains) << ',' << (pid ? "" : format_number(s.gamma)) << ','
        << format_number(s.sampling.sample_rate_hz) << ',' << (s.sampling.noise ? "on" : "off") << ','
        << metric(r, r.result.max_abs_error_m) << ',' << metric(r, r.result.rms_error_m) << ','
        << metric(r, r.result.rms_error_after_2s_m) << ',' << metric(r, r.result.final_abs_error_m) << ','
        << metric(r, s.reference_case == EhssCase::step ? r.result.settling_time_s : NAN) << ','
        << metric(r, r.result.peak_abs_u_m) << ',' << metric(r, r.result.peak_abs_load_pressure_pa) << ','
        << r.result.outcome.statistics.steps << ',' << metric(r, r.result.wall_time_s) << ','
        << r.run.group << ',' << r.run.name << ',' << (r.ok() ? "ok" : "failed") << ','
        << (r.ok() ? "" : format_number(r.result.outcome.last_output_time)) << ',' << csv_field(r.error) << '\n';
  }
  sim::write_file_atomically(path, out.str());
}

void write_summary_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path) {
  std::ostringstream out;
  out << "| case | controller | c | γ | max \\|e\\| (m) | RMS e (m) | \\|e(end)\\| (m) | settling (s) "
         "| peak \\|u\\| (m) | peak \\|P_L\\| (Pa) | steps | wall (s) |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const StudyRunResult& r : results) {
    const EhssScenario& s = r.run.scenario;
    const bool pid = r.run.controller == "pid";
    out << "| " << case_name(s.reference_case) << " | " << r.run.controller << " | " << r.run.gains << " | "
        << (pid ? "" : format_number(s.gamma)) << " | ";
    if (!r.ok()) {
      out << "failed: " << r.error.substr(0, 80) << " | | | | | | | |\n";
      continue;
    }
    out << metric(r, r.result.max_abs_error_m) << " | " << metric(r, r.result.rms_error_m) << " | "
        << metric(r, r.result.final_abs_error_m) << " | "
        << (s.reference_case == EhssCase::step ? metric(r, r.result.settling_time_s) : "") << " | "
        << metric(r, r.result.peak_abs_u_m) << " | " << metric(r, r.result.peak_abs_load_pressure_pa)
        << " | " << r.result.outcome.statistics.steps << " | " << metric(r, r.result.wall_time_s) << " |\n";
  }
  sim::write_file_atomically(path, out.str());
}

// "adaptive (robust), 5 kHz, noise": the controller, its design and how it ran.
std::string setting_label(const StudyRunResult& r) {
  const EhssSampling& sampling = r.run.scenario.sampling;
  std::string label = r.run.controller;
  if (r.run.controller != "pid") label += " (" + r.run.design + ")";
  label += sampling.sampled() ? ", " + format_number(sampling.sample_rate_hz / 1e3) + " kHz" : ", continuous";
  if (sampling.noise) label += ", noise";
  return label;
}

void write_robustness_markdown(const std::vector<StudyRunResult>& results,
                               const std::filesystem::path& path) {
  std::map<std::pair<std::string, std::string>, std::vector<double>> max_errors;
  std::map<std::pair<std::string, std::string>, int> failures, draws;
  for (const StudyRunResult& r : results) {
    if (r.run.group != "robustness") continue;
    const auto key = std::make_pair(std::string(case_name(r.run.scenario.reference_case)), setting_label(r));
    ++draws[key];
    if (r.ok()) {
      max_errors[key].push_back(r.result.max_abs_error_m);
    } else {
      ++failures[key];
    }
  }
  std::ostringstream out;
  out << "| case | controller (design, setting) | draws | median max \\|e\\| (m) | 95th percentile (m) | worst (m) | failures |\n"
         "|---|---|---|---|---|---|---|\n";
  for (const auto& [key, count] : draws) {
    const std::vector<double>& values = max_errors[key];
    auto number = [](double v) {
      char text[32];
      std::snprintf(text, sizeof text, "%.3g", v);
      return std::string(text);
    };
    out << "| " << key.first << " | " << key.second << " | " << count << " | "
        << (values.empty() ? "" : number(sim::quantile(values, 0.5))) << " | "
        << (values.empty() ? "" : number(sim::quantile(values, 0.95))) << " | "
        << (values.empty() ? "" : number(sim::quantile(values, 1.0))) << " | " << failures[key] << " |\n";
  }
  sim::write_file_atomically(path, out.str());
}

std::string number3(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", v);
  return text;
}

void write_rig_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path) {
  struct Cell {
    std::vector<double> max_errors, rms_after_2s;
    int draws = 0, failures = 0;
  };
  // (case, rate) -> controller -> cell
  std::map<std::pair<std::string, double>, std::map<std::string, Cell>> table;
  for (const StudyRunResult& r : results) {
    if (r.run.group != "rig") continue;
    Cell& cell = table[{case_name(r.run.scenario.reference_case), r.run.scenario.sampling.sample_rate_hz}][r.run.controller];
    ++cell.draws;
    if (!r.ok()) {
      ++cell.failures;
      continue;
    }
    cell.max_errors.push_back(r.result.max_abs_error_m);
    if (std::isfinite(r.result.rms_error_after_2s_m)) cell.rms_after_2s.push_back(r.result.rms_error_after_2s_m);
  }
  std::ostringstream out;
  out << "| case | rate | controller | draws | failures | median max \\|e\\| (m) | worst max \\|e\\| (m) "
         "| median RMS e, t ≥ 2 s (m) | median / γ = 0 | median / oracle |\n"
         "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [key, cells] : table) {
    const bool sine = key.first == "sine";
    auto median_of = [&](const std::string& controller) {
      const auto found = cells.find(controller);
      if (found == cells.end()) return std::nan("");
      const std::vector<double>& values = sine ? found->second.rms_after_2s : found->second.max_errors;
      return values.empty() ? std::nan("") : sim::quantile(values, 0.5);
    };
    for (const char* controller : {"adaptive", "non-adaptive", "oracle", "pid"}) {
      const auto found = cells.find(controller);
      if (found == cells.end()) continue;
      const Cell& cell = found->second;
      const double median = median_of(controller);
      out << "| " << key.first << " | " << format_number(key.second / 1e3) << " kHz | "
          << (std::string(controller) == "non-adaptive" ? "modular, γ = 0" : std::string(controller) == "adaptive" ? "modular" : controller)
          << " | " << cell.draws << " | " << cell.failures << " | "
          << (cell.max_errors.empty() ? "" : number3(sim::quantile(cell.max_errors, 0.5))) << " | "
          << (cell.max_errors.empty() ? "" : number3(sim::quantile(cell.max_errors, 1.0))) << " | "
          << (cell.rms_after_2s.empty() ? "" : number3(sim::quantile(cell.rms_after_2s, 0.5))) << " | "
          << number3(median / median_of("non-adaptive")) << " | " << number3(median / median_of("oracle")) << " |\n";
    }
  }
  out << "\nRatios compare the medians of max |e| (step) or of RMS e over t ≥ 2 s (sine).\n";
  sim::write_file_atomically(path, out.str());
}

void write_sensors_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path) {
  std::vector<double> rates;
  std::map<std::tuple<std::string, std::string, std::string>, std::map<double, std::string>> table;
  for (const StudyRunResult& r : results) {
    if (r.run.group != "sensors") continue;
    const EhssScenario& s = r.run.scenario;
    const double rate = s.sampling.sample_rate_hz;
    if (std::find(rates.begin(), rates.end(), rate) == rates.end()) rates.push_back(rate);
    std::string cell;
    if (r.ok()) {
      cell = number3(r.result.max_abs_error_m);
      if (std::isfinite(r.result.rms_error_after_2s_m)) cell += " / " + number3(r.result.rms_error_after_2s_m);
    } else {
      cell = "failed at " + format_number(r.result.outcome.last_output_time) + " s";
    }
    const std::string controller = r.run.controller == "pid" ? "pid" : r.run.controller + " (" + r.run.design + ")";
    table[{case_name(s.reference_case), controller, r.run.gains}][rate] = cell;
  }
  std::sort(rates.begin(), rates.end());
  std::ostringstream out;
  out << "| case | controller | sensors |";
  for (double rate : rates) out << ' ' << format_number(rate / 1e3) << " kHz |";
  out << "\n|---|---|---|";
  for (std::size_t i = 0; i < rates.size(); ++i) out << "---|";
  out << "\n";
  for (const auto& [key, cells] : table) {
    out << "| " << std::get<0>(key) << " | " << std::get<1>(key) << " | " << std::get<2>(key) << " |";
    for (double rate : rates) {
      const auto found = cells.find(rate);
      out << ' ' << (found == cells.end() ? std::string() : found->second) << " |";
    }
    out << "\n";
  }
  out << "\nmax |e| (m); for the sine, max |e| / RMS e over t ≥ 2 s (m). Default noise, seed 1, nominal rig.\n";
  sim::write_file_atomically(path, out.str());
}

void write_sampled_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path) {
  std::vector<double> rates;
  for (const StudyRunResult& r : results)
    if (r.run.group == "sampled" &&
        std::find(rates.begin(), rates.end(), r.run.scenario.sampling.sample_rate_hz) == rates.end())
      rates.push_back(r.run.scenario.sampling.sample_rate_hz);
  std::sort(rates.begin(), rates.end());
  // (case, controller, noise) -> cell per rate
  std::map<std::tuple<std::string, std::string, std::string>, std::map<double, std::string>> table;
  for (const StudyRunResult& r : results) {
    if (r.run.group != "sampled") continue;
    const EhssScenario& s = r.run.scenario;
    std::string cell;
    if (r.ok()) {
      char text[32];
      std::snprintf(text, sizeof text, "%.3g", r.result.max_abs_error_m);
      cell = text;
    } else {
      cell = "diverged at " + format_number(r.result.outcome.last_output_time) + " s";
    }
    const std::string controller = r.run.controller == "pid" ? r.run.controller : r.run.controller + " (" + r.run.design + ")";
    table[{case_name(s.reference_case), controller, s.sampling.noise ? "on" : "off"}][s.sampling.sample_rate_hz] = cell;
  }
  std::ostringstream out;
  out << "| case | controller | noise |";
  for (double rate : rates) out << ' ' << (rate == 0.0 ? std::string("continuous") : format_number(rate / 1e3) + " kHz") << " |";
  out << "\n|---|---|---|";
  for (std::size_t i = 0; i < rates.size(); ++i) out << "---|";
  out << '\n';
  for (const auto& [key, cells] : table) {
    out << "| " << std::get<0>(key) << " | " << std::get<1>(key) << " | " << std::get<2>(key) << " |";
    // A continuous run reads the exact state: the noisy row's is the exact row's, if there is one.
    const auto exact = table.find({std::get<0>(key), std::get<1>(key), "off"});
    const bool has_continuous = exact != table.end() && exact->second.count(0.0) > 0;
    for (double rate : rates) {
      const auto it = cells.find(rate);
      const std::string missing = rate != 0.0 ? "" : has_continuous ? "(= off)" : "(sampled only)";
      out << ' ' << (it == cells.end() ? missing : it->second) << " |";
    }
    out << '\n';
  }
  sim::write_file_atomically(path, out.str());
}

void write_noise_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path) {
  std::map<std::pair<std::string, std::string>, std::map<double, std::string>> table;
  std::map<std::pair<std::string, std::string>, std::map<int, std::string>> by_sensor;
  for (const StudyRunResult& r : results) {
    if (r.run.group != "noise") continue;
    const EhssSampling& s = r.run.scenario.sampling;
    char text[96];
    if (!r.ok()) {
      std::snprintf(text, sizeof text, "diverged at %g s", r.result.outcome.last_output_time);
    } else if (r.run.scenario.reference_case == EhssCase::step) {
      std::snprintf(text, sizeof text, "%.3g", r.result.max_abs_error_m);
    } else {
      std::snprintf(text, sizeof text, "%.3g / %.3g", r.result.max_abs_error_m, r.result.rms_error_after_2s_m);
    }
    const std::pair<std::string, std::string> key{case_name(r.run.scenario.reference_case),
                                                  r.run.controller + " (" + r.run.design + ")"};
    if (const int sensor = single_noisy_sensor(s); sensor >= 0 && s.noise)
      by_sensor[key][sensor] = text;
    else
      table[key][s.noise ? s.noise_scale : 0.0] = text;
  }
  std::ostringstream out;
  out << "5 kHz; step: max |e| (m); sine: max |e| / RMS e over [2, 10] s (m)\n\n"
         "| case | controller |";
  for (double scale : noise_scales()) out << " σ × " << format_number(scale) << " |";
  out << "\n|---|---|";
  for (std::size_t i = 0; i < noise_scales().size(); ++i) out << "---|";
  out << '\n';
  for (const auto& [key, cells] : table) {
    out << "| " << key.first << " | " << key.second << " |";
    for (double scale : noise_scales()) {
      const auto it = cells.find(scale);
      out << ' ' << (it == cells.end() ? "" : it->second) << " |";
    }
    out << '\n';
  }
  if (!by_sensor.empty()) {
    out << "\nThe default σ on one sensor at a time (the others exact, same seed)\n\n| case | controller |";
    for (const char* name : kSensorNames) out << ' ' << name << " only |";
    out << "\n|---|---|---|---|---|---|---|\n";
    for (const auto& [key, cells] : by_sensor) {
      out << "| " << key.first << " | " << key.second << " |";
      for (int sensor = 0; sensor < 5; ++sensor) {
        const auto it = cells.find(sensor);
        out << ' ' << (it == cells.end() ? "" : it->second) << " |";
      }
      out << '\n';
    }
  }
  sim::write_file_atomically(path, out.str());
}

}  // namespace backstep::scenarios
