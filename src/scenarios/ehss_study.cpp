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
#include "ehss_study_names.hpp"

namespace backstep::scenarios {
namespace {

using namespace study;  // the names the runs and the tables share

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
  // The modular design adapting, frozen and as the oracle; set up to identify (set_up_to_identify),
  // adapting and as that filter's oracle; and PID; as a drive runs them.
  auto drive_run = [](EhssCase c, const std::string& group, const std::string& setting, double rate_hz,
                      const std::string& suffix) {
    const bool pid = setting == "pid";
    const bool oracle = setting == "oracle" || setting == "identifying-oracle";
    const bool identifying = setting == "identifying" || setting == "identifying-oracle";
    const bool adapting = setting == "adaptive" || setting == "identifying";
    StudyRun run = make_design_run(c, group, pid ? "pid" : adapting ? "adaptive" : "non-adaptive",
                                   pid ? EhssDesign::thesis : EhssDesign::modular, suffix);
    if (oracle) {
      run.scenario.gamma = 1.0;
      run.scenario.estimates = EhssEstimates::truth;
      run.name += "_oracle";
    }
    if (identifying) {
      set_up_to_identify(run.scenario);
      run.name += "_identifying";
    }
    run.controller = setting;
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
        for (const RigSetting& setting : kRigSettings) {
          char suffix[48];
          std::snprintf(suffix, sizeof suffix, "_rig_%gkHz_draw%03d", rate / 1e3, draw);
          StudyRun run = drive_run(c, "rig", setting.name, rate, suffix);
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
                                         std::string("_5kHz_") + ehss_sensor_names()[channel] + "_only");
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

}  // namespace backstep::scenarios
