// The thesis' design studies (section 4.5.1) on our design, with baselines and a robustness
// study: a list of EHSS runs executed in parallel, each trace kept, one summary table.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "backstep/scenarios/ehss_simulation.hpp"

namespace backstep::scenarios {

struct StudyRun {
  std::string name;        // file stem of its trace, unique
  std::string group;       // "gains", "adaptation", "thesis", "baseline", "robustness"
  std::string controller;  // "adaptive", "non-adaptive", "pid"
  std::string gains;       // "10" for c_i = 10, or "100,100,50,50,50"
  std::string design = "thesis";  // the design the adaptive and non-adaptive rows belong to
  EhssScenario scenario;
  bool keep_trace = true;
  int draw = -1;           // robustness draw index, -1 otherwise
};

struct StudyRunResult {
  StudyRun run;
  EhssRunResult result;
  std::string error;  // set when the run failed or could not start
  bool ok() const { return error.empty() && result.outcome.completed; }
};

struct StudyOptions {
  std::filesystem::path out_dir;
  int jobs = 1;
  int robustness_draws = 100;
  std::uint64_t seed = 20261213;
  double parameter_spread = 0.2;  // each physical parameter within ±20 % of Table 4.2
};

/// The design-parameter runs: for the step and the sine, c_i = c ∈ {1, 10, 100} at γ = 1,
/// γ ∈ {0.1, 0.5, 1} at c_i = 10 (γ = 1, c = 10 is one run), the thesis' gains, and the
/// baselines (non-adaptive backstepping γ = 0 with the thesis' gains, PID).
std::vector<StudyRun> design_study_runs();
/// `draws` plants with every physical parameter uniform within ±spread of Table 4.2, step and
/// sine: the thesis design (adaptive and γ = 0) and PID in continuous time, and, for the first
/// `sampled_draws` plants, the robust design in continuous time and the robust design and PID
/// sampled at 5 kHz with the default noise;
/// reproducible from `seed`.
std::vector<StudyRun> robustness_runs(int draws, std::uint64_t seed, double spread, int sampled_draws = 0);

/// The sampled-data study: continuous and sample rates {1, 5, 20} kHz ({1, 2, 5, 10, 20, 50,
/// 100} kHz in the long study), noise off and on (the default sensor noise; continuous runs read
/// the exact state), for the thesis and the robust design, each with and without adaptation
/// (γ = 0), and PID; step and sine. Traces are kept only at 5 kHz.
std::vector<StudyRun> sampled_study_runs(bool long_study);
/// The sample rates of sampled_study_runs(long_study), Hz (0 = continuous).
std::vector<double> sampled_study_rates_hz(bool long_study);
/// The robust design at 5 kHz with and without adaptation, the default noise's σ scaled by
/// {0, 0.1, 0.3, 1, 3}, and the default σ on one sensor at a time: at which sensor quality
/// each goal holds, and which sensor's noise the error comes from.
std::vector<StudyRun> noise_scale_runs();

/// The rig as a drive has it (sensors x_L, P_L, x_v, 1 µm encoder, the default noise): `draws`
/// plants within ±spread (the robustness study's, same seeds), step and sine, at 5 and 2 kHz:
/// the modular design adapting, with γ = 0, and with the rig's true parameters (the oracle),
/// and PID (group "rig"); and on the nominal rig at 1, 2, 5, 10 kHz the sensor sets all,
/// x_L,P_L,x_v and x_L,P_L for the modular design (where it runs), the robust design and PID
/// (group "sensors").
std::vector<StudyRun> rig_study_runs(int draws, std::uint64_t seed, double spread);

/// Runs everything on `jobs` threads (fewer if the system gives fewer); progress(done, total,
/// elapsed_s, name) after each run. After request_stop() no further run starts and the running
/// ones stop at their next row (their traces kept as partial files); the runs never started
/// have an empty result and no error.
std::vector<StudyRunResult> run_study_runs(
    const std::vector<StudyRun>& runs, const std::filesystem::path& out_dir, int jobs,
    const std::function<void(int, int, double, const std::string&)>& progress);

/// The summary table: one row per run, failures included with their reason and the simulated
/// time at which they stopped (diverged_at_s). Each writer replaces its file atomically (see
/// AtomicFile) and throws std::runtime_error naming the file when it cannot be written.
void write_summary_csv(const std::vector<StudyRunResult>& results, const std::filesystem::path& path);
void write_summary_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path);
/// max |e| over the robustness draws per case and controller: median, 95th percentile, worst,
/// failures.
void write_robustness_markdown(const std::vector<StudyRunResult>& results,
                               const std::filesystem::path& path);
/// max |e| of the sampled study as a table of (case, controller, noise) against sample rate,
/// a diverged run shown with the time it stopped.
void write_sampled_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path);
/// The noise-scale runs as a table of (case, controller) against σ scale.
void write_noise_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path);
/// The "rig" runs per case, rate and controller: draws, median and worst max |e|, median RMS e
/// over t ≥ 2 s, failures, and the medians relative to γ = 0 and to the oracle on the same plants.
void write_rig_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path);
/// The "sensors" runs as a table of (case, controller, sensors) against sample rate: max |e|
/// (and, for the sine, RMS e over t ≥ 2 s).
void write_sensors_markdown(const std::vector<StudyRunResult>& results, const std::filesystem::path& path);

}  // namespace backstep::scenarios
