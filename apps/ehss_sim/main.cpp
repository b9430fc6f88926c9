// ehss_sim: simulate the thesis' electro-hydraulic servo system under the adaptive
// tuning-function controller and write the closed-loop trace as CSV.
//
// Exit status (docs/cli.md): 0 success (also --help, --version); 2 bad input, nothing
// written; 3 the simulation or a write failed (the rows until then kept in
// <stem>.partial.csv), or an internal error; 128 + n killed by signal n (SIGINT, SIGTERM,
// SIGHUP stop the run at its next row, keep the partial file, then re-raise the signal).
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cfloat>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <new>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include "backstep/scenarios/ehss_closed_loop.hpp"
#include "backstep/scenarios/ehss_identification.hpp"
#include "backstep/scenarios/ehss_options.hpp"
#include "backstep/scenarios/ehss_scenario_file.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/scenarios/ehss_study.hpp"
#include "backstep/scenarios/example_266.hpp"
#include "backstep/sim/trace.hpp"
#include "terminal_text.hpp"

namespace {

using backstep::scenarios::EhssCase;
using backstep::scenarios::EhssPlantKind;
using backstep::scenarios::EhssScenario;

constexpr int kExitBadInput = 2;
constexpr int kExitSimulationFailed = 3;  // also a write error or an internal error

// Limits (docs/cli.md): those of a run's rows (about 430 bytes each, so the default is ~4.3 GB),
// samples, γ, the delay and the seed are the library's (ehss_simulation.hpp); here the threads
// and robustness draws of the study (each draw is six runs whose results, ~2 KB each, are held
// until the summary).
using backstep::scenarios::kDefaultMaxRows;
using backstep::scenarios::kMaxRowsLimit;
constexpr int kMaxJobs = 256;
constexpr int kMaxDraws = 10'000;

// ---- Validators -----------------------------------------------------------------------------
// CLI11 prefixes their messages with the flag's name: "--rtol: must be positive, got 0".
// Every option uses one of them, so a value that is really the next flag ("--out --case") is
// refused as a missing value.

std::string missing_value(const std::string& text) { return "is missing its value (next came " + text + ")"; }
bool looks_like_flag(const std::string& text) { return text.rfind("--", 0) == 0; }

// Numbers are read one way on every flag, as a scenario file (TOML) writes them: decimal, no
// spaces, an optional sign (the scenario schema's grammar). Neither strtod's hex, "inf" and
// leading spaces nor strtoll's base prefixes get through, and the validators hand CLI11 the
// number rewritten canonically, so that its own conversion cannot read it otherwise ("010" is
// ten, never eight).
// A decimal integer in [lo, hi] (unsigned: up to 2^64 - 1 when hi is given as such).
CLI::Validator integer_in(long long lo, unsigned long long hi) {
  const bool positive = lo == 1 && hi == static_cast<unsigned long long>(LLONG_MAX);
  const std::string range = backstep::scenarios::ehss_integer_range_text(lo, hi);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        if (looks_like_flag(text)) return missing_value(text);
        if (!backstep::scenarios::is_ehss_decimal_integer(text)) return "must be " + range + ", got '" + text + "'";
        errno = 0;
        if (text[0] == '-') {
          const long long value = std::strtoll(text.c_str(), nullptr, 10);
          if (errno == ERANGE || value < lo) return "must be " + range + ", got " + text;
          text = std::to_string(value);
        } else {
          const unsigned long long value = std::strtoull(text.c_str(), nullptr, 10);
          if (errno == ERANGE || value > hi || (lo > 0 && value < static_cast<unsigned long long>(lo)))
            return "must be " + range + ", got " + text;
          text = std::to_string(value);
        }
        return {};
      },
      positive ? "POSITIVE" : "[" + std::to_string(lo) + "," + std::to_string(hi) + "]");
}

// Any text that is not the next flag and not empty (file names, lists, choices).
CLI::Validator string_value() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        if (looks_like_flag(text)) return missing_value(text);
        if (text.empty()) return "is empty";
        return {};
      },
      "");
}

// A scenario field's flag: the schema reads the text and judges it by the field's rule.
CLI::Validator field_value(const std::string& key) {
  return CLI::Validator(
      [key](std::string& text) -> std::string {
        using namespace backstep::sim;
        using namespace backstep::scenarios;
        EhssScenario scratch = EhssScenario::defaults(EhssCase::step);
        const std::vector<EhssField> fields = ehss_scenario_fields(scratch);
        const EhssField& field = *find_ehss_field(fields, key);
        try {
          field.set_text(text);
        } catch (const EhssFieldError& e) {
          return e.what();
        }
        return field.rule_problem().value_or(std::string());
      },
      "");
}

const CLI::Validator kText = string_value();

// ---- Signals --------------------------------------------------------------------------------

extern "C" void on_stop_signal(int signal_number) { backstep::sim::request_stop(signal_number); }

// SIGINT, SIGTERM, SIGHUP ask the run to stop at its next row; SA_RESETHAND: a second one
// kills at once (for a run stuck inside one output interval). A signal ignored at start (nohup,
// background jobs) stays ignored.
void install_signal_handlers() {
  for (int signal_number : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(signal_number, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
    struct sigaction action {};
    action.sa_handler = on_stop_signal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND | SA_RESTART;
    ::sigaction(signal_number, &action, nullptr);
  }
  // A file size limit (ulimit -f) then fails the write with EFBIG (exit 3, partial kept)
  // instead of killing the process with a core dump and the temporary file left behind.
  std::signal(SIGXFSZ, SIG_IGN);
}

// After the cleanup: die of the signal, so that the caller sees it (exit status 128 + n).
[[noreturn]] void die_of_signal(int signal_number) {
  std::fflush(nullptr);
  std::signal(signal_number, SIG_DFL);
  std::raise(signal_number);
  ::_exit(128 + signal_number);
}

// ---- Output ---------------------------------------------------------------------------------

// Whether two paths name one file: the same path once links are followed (a dangling link
// names its target), or the same inode (a hard link).
bool same_file(const std::filesystem::path& a, const std::filesystem::path& b) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto resolved = [&ec](const fs::path& p) {
    fs::path target = p;
    try {
      target = backstep::sim::resolve_output_path(p);
    } catch (const std::exception&) {  // not a file to write: compared as it is
    }
    return fs::weakly_canonical(fs::absolute(target, ec), ec);
  };
  if (resolved(a) == resolved(b)) return true;
  return fs::equivalent(a, b, ec) && !ec;
}

// Why the outputs of a run would overwrite each other or the scenario they come from (a
// message naming the flag), or std::nullopt. A trace's partial file counts as its output.
std::optional<std::string> find_output_clash(const std::string& out, const std::string& modes,
                                             const std::string& scenario) {
  using backstep::sim::CsvTraceFile;
  if (!scenario.empty()) {
    if (same_file(out, scenario)) return "--out: '" + out + "' is the --scenario file";
    if (!modes.empty() && same_file(modes, scenario)) return "--modes: '" + modes + "' is the --scenario file";
  }
  if (modes.empty()) return std::nullopt;
  if (same_file(out, modes)) return "--modes: '" + modes + "' is the file --out writes ('" + out + "')";
  const auto partial_of = [](const std::string& path) {
    try {
      return CsvTraceFile::partial_path(backstep::sim::resolve_output_path(path));
    } catch (const std::exception&) {
      return CsvTraceFile::partial_path(path);
    }
  };
  if (same_file(partial_of(out), modes))
    return "--modes: '" + modes + "' is where --out keeps a failed run's rows";
  if (same_file(partial_of(modes), out))
    return "--out: '" + out + "' is where --modes keeps a failed run's rows";
  return std::nullopt;
}

// Ends a trace: commits it, or after `failure` (or a failed commit) keeps it as partial.
// Returns the failure ("" on success) with the path of what was kept appended.
std::string finish_trace(backstep::sim::CsvTraceFile& file, std::string failure) {
  if (failure.empty() && backstep::sim::stop_signal() != 0)
    failure = backstep::sim::StopRequested(backstep::sim::stop_signal()).what();
  if (failure.empty()) {
    try {
      file.commit();
      return {};
    } catch (const std::exception& e) {
      failure = e.what();
      if (file.finished()) return failure;  // the move failed; the message names the kept data
    }
  }
  try {
    const std::filesystem::path partial = file.keep_as_partial(failure);
    return failure + "; the rows written until then are in " + partial.string() +
           (file.partial_marked() ? " (marked partial)" : " (no room left even for its # PARTIAL line)");
  } catch (const std::exception& e) {
    return failure + "; " + e.what();
  }
}

// What a run asks beyond its scenario: where it writes, its limits, the scenario file.
struct RunCommand {
  long long max_rows = kDefaultMaxRows;
  long long max_samples = backstep::scenarios::kDefaultMaxSamples;
  std::string out;
  std::string modes_out;
  std::string scenario_path;
  bool print_scenario = false;
};

// One flag per scenario field that has one, from the schema: its help, what it takes, its
// default (both cases' where they differ). `texts` receives the given texts by field key.
void add_field_flags(CLI::App& app, std::map<std::string, std::string>& texts) {
  using namespace backstep::sim;
  using namespace backstep::scenarios;
  EhssScenario step = EhssScenario::defaults(EhssCase::step), sine = EhssScenario::defaults(EhssCase::sine);
  const std::vector<EhssField> step_fields = ehss_scenario_fields(step), sine_fields = ehss_scenario_fields(sine);
  for (const EhssField& field : step_fields) {
    if (field.flag.empty()) continue;
    const std::string step_default = field.text(), sine_default = find_ehss_field(sine_fields, field.key)->text();
    const bool follows_case = step_default != sine_default && field.key != "reference.case";
    const std::string default_text = follows_case ? "step: " + step_default + ", sine: " + sine_default : step_default;
    std::string help = field.help;
    if (!help.empty()) help[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(help[0])));
    app.add_option("--" + field.flag, texts[field.key], help + " [" + default_text + "]")
        ->type_name(field.kind())
        ->check(kText)
        ->check(field_value(field.key));
  }
}

struct StudyCommand {
  std::string out;
  int jobs = static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, unsigned(kMaxJobs)));
  int draws = 100;
  int sampled_draws = -1;  // -1: 20, or 100 in the long study
  bool long_study = false;
  bool skip_sampled = false;
  bool rig = false;
  std::uint64_t seed = 20261213;
};

struct IdentifyCommand {
  std::string log;
  std::string scenario;
};

// `ehss_sim identify`: the log through the identifier; the nominal model it finds to stdout.
int run_identify(const IdentifyCommand& command) {
  using namespace backstep::sim;
  using namespace backstep::scenarios;
  EhssScenario scenario = EhssScenario::defaults(EhssCase::sine);
  try {
    if (!command.scenario.empty()) scenario = read_ehss_scenario_file(command.scenario).scenario;
  } catch (const EhssScenarioFileError& e) {
    std::cerr << "ehss_sim: error: --scenario: " << e.what() << "\n";
    return kExitBadInput;
  }
  EhssIdentification identification;
  try {
    identification = identify_ehss(scenario, read_ehss_log(command.log));
  } catch (const EhssLogError& e) {
    std::cerr << "ehss_sim: error: --log: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "ehss_sim: error: identify: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "ehss_sim: identification failed: " << e.what() << "\n";
    return kExitSimulationFailed;
  }
  write_ehss_identification(std::cout, identification, command.log);
  std::cout.flush();
  if (!std::cout) {
    std::cerr << "ehss_sim: error: identify: writing to stdout failed\n";
    return kExitSimulationFailed;
  }
  return 0;
}

// `ehss_sim study`: every run of the design study, the baselines, the robustness draws and
// example (2.66); traces and tables in the output folder.
// The study's folder: created if missing; if it exists, every file the study will replace is
// checked first (refused before hours of work). False after the error was reported.
bool prepare_study_folder(const std::filesystem::path& dir, const std::vector<std::filesystem::path>& outputs) {
  namespace fs = std::filesystem;
  using backstep::sim::check_output_path;
  std::error_code ec;
  try {
    if (fs::exists(fs::symlink_status(dir, ec)) || fs::exists(dir, ec)) {
      if (!fs::is_directory(dir, ec)) throw std::runtime_error("'" + dir.string() + "' is not a folder");
      if (::access(dir.c_str(), W_OK) != 0)
        throw std::runtime_error("output folder '" + dir.string() + "' is not writable");
      for (const fs::path& path : outputs) check_output_path(path);
    } else {
      fs::create_directories(dir, ec);
      if (ec || !fs::is_directory(dir)) throw std::runtime_error("cannot create folder '" + dir.string() + "'");
    }
  } catch (const std::exception& e) {
    std::cerr << "ehss_sim: error: --out: " << e.what() << "\n";
    return false;
  }
  return true;
}

void study_progress(int done, int total, double elapsed, const std::string& name) {
  const double remaining = elapsed / done * (total - done);
  std::fprintf(stderr, "\r[%d/%d] %-40s elapsed %5.0f s, about %4.0f s left", done, total, name.c_str(), elapsed,
               remaining);
  if (done == total) std::fputc('\n', stderr);
}

// `ehss_sim study --rig`: the modular design on the rig as a drive has it (rig.md, sensors.md).
int run_rig_study(const StudyCommand& command) {
  namespace fs = std::filesystem;
  using namespace backstep::sim;
  using namespace backstep::scenarios;
  const fs::path dir(command.out);
  const std::vector<fs::path> outputs{dir / "rig.csv", dir / "rig.md", dir / "sensors.md"};
  if (!prepare_study_folder(dir, outputs)) return kExitBadInput;
  install_signal_handlers();
  std::fprintf(stderr, "ehss_sim study --rig: %d plants within ±20 %% of Table 4.2, sensors x_L, P_L, x_v\n",
               command.draws);
  const std::vector<StudyRunResult> results =
      run_study_runs(rig_study_runs(command.draws, command.seed, 0.2), dir, command.jobs, study_progress);
  if (const int signal_number = stop_signal()) {
    std::cerr << "\nehss_sim study: interrupted by " << signal_name(signal_number) << "\n";
    die_of_signal(signal_number);
  }
  try {
    write_summary_csv(results, dir / "rig.csv");
    write_rig_markdown(results, dir / "rig.md");
    write_sensors_markdown(results, dir / "sensors.md");
  } catch (const std::exception& e) {
    std::cerr << "ehss_sim study: error: " << e.what() << "\n";
    return kExitSimulationFailed;
  }
  std::fprintf(stderr, "ehss_sim study --rig: %s, %s\n", ehss_sim::printable((dir / "rig.md").string()).c_str(),
               ehss_sim::printable((dir / "sensors.md").string()).c_str());
  return 0;
}

// Every file the study writes (checked before any run), traces and their partial files too.
std::vector<std::filesystem::path> study_outputs(const std::filesystem::path& dir, bool robustness,
                                                 const std::vector<backstep::scenarios::StudyRun>& design_runs,
                                                 const std::vector<backstep::scenarios::StudyRun>& sampled_runs) {
  using backstep::sim::CsvTraceFile;
  std::vector<std::filesystem::path> outputs{dir / "summary.csv", dir / "summary.md", dir / "example266.csv",
                                             CsvTraceFile::partial_path(dir / "example266.csv"), dir / "sampled.csv",
                                             dir / "sampled.md", dir / "noise.csv", dir / "noise.md"};
  if (robustness) outputs.insert(outputs.end(), {dir / "robustness.csv", dir / "robustness.md"});
  for (const auto* runs : {&design_runs, &sampled_runs})
    for (const auto& run : *runs)
      if (run.keep_trace)
        outputs.insert(outputs.end(), {dir / (run.name + ".csv"), CsvTraceFile::partial_path(dir / (run.name + ".csv"))});
  return outputs;
}

// Example (2.66) into example266.csv: "" when it completed, else why (the rows kept as partial).
std::string run_example_trace(const std::filesystem::path& dir) {
  using namespace backstep::sim;
  try {
    CsvTraceFile example(dir / "example266.csv");
    std::string failure;
    try {
      const SimulationOutcome outcome = backstep::scenarios::run_example_266(20.0, example);
      failure = outcome.completed ? "" : outcome.failure;
    } catch (const std::exception& e) {
      failure = e.what();
    }
    return finish_trace(example, failure);
  } catch (const std::exception& e) {
    return e.what();
  }
}

// Stops the study after a signal, its runs in progress kept as partial files.
void stop_if_interrupted() {
  if (const int signal_number = backstep::sim::stop_signal()) {
    std::cerr << "\nehss_sim study: interrupted by " << backstep::sim::signal_name(signal_number)
              << "; the traces of the runs in progress are kept as partial files\n";
    die_of_signal(signal_number);
  }
}

int run_study(const StudyCommand& command) {
  namespace fs = std::filesystem;
  using namespace backstep::scenarios;
  if (command.rig) return run_rig_study(command);
  const fs::path dir(command.out);
  const std::vector<StudyRun> design_runs = design_study_runs();
  const std::vector<StudyRun> sampled_runs =
      command.skip_sampled ? std::vector<StudyRun>{} : sampled_study_runs(command.long_study);
  if (!prepare_study_folder(dir, study_outputs(dir, command.draws > 0, design_runs, sampled_runs))) return kExitBadInput;
  install_signal_handlers();  // before any trace's temporary exists
  int write_failures = 0;
  // Runs a part of the study, then writes its tables (a table that cannot be written is counted).
  auto part = [&](const std::vector<StudyRun>& runs, const std::string& name, auto write_table) {
    const std::vector<StudyRunResult> results = run_study_runs(runs, dir, command.jobs, study_progress);
    stop_if_interrupted();
    for (const auto& [writer, path] : {std::pair{write_summary_csv, dir / (name + ".csv")},
                                       std::pair{write_table, dir / (name + ".md")}}) {
      try {
        writer(results, path);
      } catch (const std::exception& e) {
        ++write_failures;
        std::cerr << "\nehss_sim study: error: " << e.what() << "\n";
      }
    }
    return results;
  };
  std::fprintf(stderr, "ehss_sim study: design runs\n");
  const std::vector<StudyRunResult> design = part(design_runs, "summary", write_summary_markdown);
  std::vector<StudyRunResult> robustness;
  if (command.draws > 0) {
    std::fprintf(stderr, "ehss_sim study: robustness, %d plants within ±20 %% of Table 4.2\n", command.draws);
    const int sampled_draws =
        std::min(command.draws, command.sampled_draws >= 0 ? command.sampled_draws : (command.long_study ? 100 : 20));
    robustness = part(robustness_runs(command.draws, command.seed, 0.2, sampled_draws), "robustness",
                      write_robustness_markdown);
  }
  if (!command.skip_sampled) {
    std::fprintf(stderr, "ehss_sim study: sampled data, rates %s kHz and continuous, noise off and on\n",
                 command.long_study ? "1-100" : "1, 5, 20");
    part(sampled_runs, "sampled", write_sampled_markdown);
    std::fprintf(stderr, "ehss_sim study: the robust and modular designs' noise scale at 5 kHz\n");
    part(noise_scale_runs(), "noise", write_noise_markdown);
  }
  const std::string example_failure = run_example_trace(dir);
  stop_if_interrupted();
  if (!example_failure.empty()) std::cerr << "ehss_sim study: example (2.66) failed: " << example_failure << "\n";

  int failed = 0;
  for (const auto& r : design)
    if (!r.ok()) {
      ++failed;
      std::cerr << "ehss_sim study: run " << r.run.name << " failed: " << r.error << "\n";
    }
  int robustness_failed = 0;
  for (const auto& r : robustness) robustness_failed += r.ok() ? 0 : 1;
  std::fprintf(stderr, "ehss_sim study: %zu design runs (%d failed), %zu robustness runs (%d failed), "
               "%d files not written -> %s\n",
               design.size(), failed, robustness.size(), robustness_failed, write_failures, ehss_sim::printable(dir.string()).c_str());
  return failed == 0 && example_failure.empty() && write_failures == 0 ? 0 : kExitSimulationFailed;
}

// The modes of the linearized loop along the run, and on stderr the period they allow.
void write_modes(const backstep::scenarios::EhssRunResult& result, backstep::sim::CsvTraceFile& file) {
  file.header({"t", "fastest_rad_s", "fastest_damping", "euler_max_period_s", "limiting_re_rad_s",
               "limiting_im_rad_s", "growing_modes", "sampled_max_period_s"});
  const backstep::scenarios::EhssModeSample* euler = nullptr;
  const backstep::scenarios::EhssModeSample* sampled = nullptr;
  for (const auto& m : result.modes) {
    file.row({m.t, m.fastest_rad_s, m.fastest_damping, m.max_stable_period_s, m.limiting_real,
              m.limiting_imag, static_cast<double>(m.growing_modes), m.sampled_max_stable_period_s});
    if (euler == nullptr || m.max_stable_period_s < euler->max_stable_period_s) euler = &m;
    if (sampled == nullptr || m.sampled_max_stable_period_s < sampled->sampled_max_stable_period_s) sampled = &m;
  }
  file.commit();
  if (euler != nullptr)
    std::fprintf(stderr,
                 "ehss_sim: modes: fastest-mode (Euler) bound on the sample period %.3g s (%.3g kHz), set at "
                 "t = %.3g s by %.4g%+.4gi rad/s; sampled-data linearization: %.3g s (%.3g kHz) at t = %.3g s\n",
                 euler->max_stable_period_s, 1e-3 / euler->max_stable_period_s, euler->t, euler->limiting_real,
                 euler->limiting_imag, sampled->sampled_max_stable_period_s,
                 1e-3 / sampled->sampled_max_stable_period_s, sampled->t);
}

// The run's own flags beside the scenario fields': limits, outputs, the scenario file.
void add_run_flags(CLI::App& app, RunCommand& o) {
  app.add_option("--max-rows", o.max_rows, "Refuse a run that would write more rows (~430 bytes each)")
      ->transform(integer_in(1, kMaxRowsLimit))->capture_default_str();
  app.add_option("--max-samples", o.max_samples, "Refuse a sampled run that would take more samples")
      ->transform(integer_in(1, backstep::scenarios::kMaxSamplesLimit))->capture_default_str();
  app.add_option("--out", o.out, "Output CSV path (default: ehss_<case>.csv); only a regular file (or a link to one) is replaced")
      ->check(kText);
  app.add_option("--modes", o.modes_out,
                 "Linearize the continuous loop (the modular design: its sampled law, estimates held) every "
                 "10 ms of the run and write its modes to this CSV "
                 "(fastest mode, the largest sample period an explicit update keeps stable)")
      ->check(kText);
  app.add_option("--scenario", o.scenario_path,
                 "Read the scenario from this TOML file (docs/scenario-files.md): rig, nominal model, design, "
                 "reference, simulation settings; the flags given here override it")
      ->check(kText);
  app.add_flag(
      "--print-scenario", o.print_scenario,
      "Write the scenario (the defaults, then --scenario, then the flags) as a commented TOML file to "
      "stdout instead of running it");
}

CLI::App* add_study_command(CLI::App& app, StudyCommand& study) {
  CLI::App* study_app = app.add_subcommand(
      "study", "Run the design-parameter study (c, γ), the baselines (PID, non-adaptive), the "
               "robustness study and example (2.66); traces, summary.csv/.md in --out");
  study_app->add_option("--out", study.out, "Output folder (created if missing)")->check(kText)->required();
  study_app->add_option("--jobs", study.jobs, "Parallel runs (at most 256)")
      ->transform(integer_in(1, kMaxJobs))->capture_default_str();
  study_app->add_option("--draws", study.draws, "Robustness draws (0: none; at most 10000)")
      ->transform(integer_in(0, kMaxDraws))->capture_default_str();
  study_app->add_option("--seed", study.seed, "Seed of the robustness draws")
      ->transform(integer_in(0, std::numeric_limits<std::uint64_t>::max()))->capture_default_str();
  study_app->add_option("--sampled-draws", study.sampled_draws,
                        "Robustness draws also run sampled at 5 kHz with noise (robust and modular designs, PID); "
                        "default 20, 100 with --long")
      ->transform(integer_in(0, kMaxDraws));
  study_app->add_flag("--skip-sampled", study.skip_sampled,
                      "Leave out the sampled-data and noise-scale parts (a quick check of the rest)");
  study_app->add_flag("--rig", study.rig,
                      "Only the study of the rig as a drive has it: the modular design (adapting, γ = 0, the oracle; "
                      "set up to identify, adapting and as that filter's oracle) and PID on --draws plants at 5 and "
                      "2 kHz with sensors x_L, P_L, x_v, and the sensor sets at 1-10 kHz (rig.csv, rig.md, "
                      "sensors.md)");
  study_app->add_flag("--long", study.long_study,
                      "The long study: sample rates 1, 2, 5, 10, 20, 50, 100 kHz (default 1, 5, 20) and 100 "
                      "sampled robustness draws");
  return study_app;
}

CLI::App* add_identify_command(CLI::App& app, IdentifyCommand& identify) {
  CLI::App* identify_app = app.add_subcommand(
      "identify", "Identify the rig from a drive's log (CSV: t, u, x_L, P_L, x_v; SI units) with the modular "
                  "design's identifier; write the identified [controller_nominal] of a scenario file, each "
                  "parameter with its σ, to stdout");
  identify_app->add_option("--log", identify.log, "The log (an ehss_sim trace works too: its *_meas columns)")
      ->check(kText)->required();
  identify_app->add_option("--scenario", identify.scenario,
                           "The nominal model, the identifier's tuning and the sensors' σ (default: the thesis' \"*\" "
                           "model, the default sensor noise)")
      ->check(kText);
  return identify_app;
}

// The scenario of a parsed command line: the defaults of its case, then the file, then every
// flag given. Throws CLI::ValidationError naming the flag (or the file's place) of a refusal.
EhssScenario scenario_of(const CLI::App& app, const RunCommand& o, const std::map<std::string, std::string>& texts) {
  using namespace backstep::scenarios;
  const auto given = [&app](const std::string& flag) { return app.count(flag) > 0; };
  // The case chooses the defaults: read first, by the schema's own reading of the flag.
  std::optional<EhssCase> flag_case;
  if (given("--case")) {
    EhssScenario read;
    find_ehss_field(ehss_scenario_fields(read), "reference.case")->set_text(texts.at("reference.case"));
    flag_case = read.reference_case;
  }
  std::optional<EhssScenarioFile> file;
  EhssScenario scenario = EhssScenario::defaults(flag_case.value_or(EhssCase::step));
  if (!o.scenario_path.empty()) {
    try {
      file = read_ehss_scenario_file(o.scenario_path, flag_case);
    } catch (const EhssScenarioFileError& e) {
      throw CLI::ValidationError("--scenario", e.what());
    }
    scenario = file->scenario;
  }
  for (const EhssField& field : ehss_scenario_fields(scenario))
    if (!field.flag.empty() && given("--" + field.flag)) field.set_text(texts.at(field.key));
  if (!o.modes_out.empty()) scenario.modes_interval_s = kModesInterval_s;
  if (const auto rows = find_row_limit_problem(scenario, o.max_rows)) throw CLI::ValidationError("--max-rows", *rows);
  if (const auto samples = find_sample_limit_problem(scenario, o.max_samples))
    throw CLI::ValidationError("--max-samples", *samples);
  // The library's own refusal, named by the flag that set the field, else by the file.
  if (const auto problem = find_ehss_scenario_problem(scenario)) {
    const char* option = ehss_flag_of_field(problem->field);
    const std::string flag = option != nullptr ? std::string("--") + option : std::string();
    if (!flag.empty() && given(flag)) throw CLI::ValidationError(flag, problem->message);
    if (file) throw CLI::ValidationError("--scenario", file->where(problem->field) + ": " + problem->message);
    throw CLI::ValidationError(problem->field, problem->message);
  }
  return scenario;
}

int print_scenario(const EhssScenario& scenario) {
  std::signal(SIGXFSZ, SIG_IGN);  // a file size limit: EFBIG and exit 3, not death by signal
  backstep::scenarios::write_ehss_scenario(std::cout, scenario);
  std::cout.flush();
  if (!std::cout) {
    std::cerr << "ehss_sim: error: --print-scenario: writing to stdout failed\n";
    return kExitSimulationFailed;
  }
  return 0;
}

// The run's summary on stderr: what ran, its errors, the integrator's work, the estimates.
void report_run(const EhssScenario& scenario, const backstep::scenarios::EhssRunResult& result,
                const std::string& out) {
  using namespace backstep::scenarios;
  const auto& stats = result.outcome.statistics;
  const char* design = scenario.design == EhssDesign::robust    ? "robust design"
                       : scenario.design == EhssDesign::modular ? "modular design"
                                                                : "thesis design";
  const std::string controller_label =
      scenario.controller_kind == EhssControllerKind::pid
          ? std::string("PID controller")
          : std::string(design) + (result.generated_law ? " (closed form)" : " (dual-number core)");
  const bool arkode = scenario.sampling.sampled() && scenario.sampling.integrator == backstep::sim::PieceIntegrator::arkode;
  std::fprintf(stderr,
               "ehss_sim: %s case, %s plant, %s: %ld rows -> %s\n"
               "  max|e| = %.3e m, rms e = %.3e m, |e(end)| = %.3e m, peak |u| = %.3e m\n"
               "  %s: %ld steps, %ld rhs evaluations, %ld Jacobians; wall %.2f s\n",
               scenario.reference_case == EhssCase::step ? "step" : "sine",
               scenario.plant == EhssPlantKind::real ? "real" : "matched", controller_label.c_str(), result.rows,
               ehss_sim::printable(out).c_str(), result.max_abs_error_m, result.rms_error_m, result.final_abs_error_m,
               result.peak_abs_u_m, arkode ? "ARKODE" : "CVODE", stats.steps, stats.total_rhs_calls(),
               stats.jacobian_evaluations, result.wall_time_s);
  if (result.estimates.empty()) return;
  std::fputs("  estimates at the end (per unit): value ± σ [the rig's value]\n", stderr);
  for (const auto& e : result.estimates)
    std::fprintf(stderr, "    %-6s %+.5e ± %.2e [%+.5e]%s\n", e.name.c_str(), e.value, e.sd, e.truth,
                 e.at_bound ? " on its bound" : "");
}

// Runs the scenario into --out (and --modes): the files opened before the run, kept as partial
// after a failure, a signal's stop re-raised once they are cleaned up.
int run_scenario(const EhssScenario& scenario, const RunCommand& o) {
  using backstep::sim::CsvTraceFile;
  using backstep::sim::stop_signal;
  if (const auto clash = find_output_clash(o.out, o.modes_out, o.scenario_path)) {
    std::cerr << "ehss_sim: error: " << *clash << "\n";
    return kExitBadInput;
  }
  install_signal_handlers();  // before the temporary exists: a signal must never leave it behind
  std::unique_ptr<CsvTraceFile> file, modes_file;
  try {
    file = std::make_unique<CsvTraceFile>(o.out);
  } catch (const std::exception& e) {
    std::cerr << "ehss_sim: error: --out: " << e.what() << "\n";
    return kExitBadInput;
  }
  if (!o.modes_out.empty()) {
    try {
      modes_file = std::make_unique<CsvTraceFile>(o.modes_out);
    } catch (const std::exception& e) {
      std::cerr << "ehss_sim: error: --modes: " << e.what() << "\n";
      return kExitBadInput;
    }
  }
  backstep::scenarios::EhssRunResult result;
  std::string failure;
  try {
    result = backstep::scenarios::run_ehss_simulation(scenario, *file);
    if (!result.outcome.completed) failure = result.outcome.failure;
  } catch (const std::invalid_argument& e) {
    std::cerr << "ehss_sim: error: " << e.what() << "\n";
    return kExitBadInput;  // nothing was written; the temporary file is removed with `file`
  } catch (const std::exception& e) {
    failure = e.what();  // the header could not be written
  }
  failure = finish_trace(*file, failure);
  if (failure.empty() && modes_file) {
    try {
      write_modes(result, *modes_file);
    } catch (const std::exception& e) {
      std::cerr << "ehss_sim: error: --modes: " << e.what() << "\n";
      modes_file.reset();
      if (const int signal_number = stop_signal()) die_of_signal(signal_number);
      return kExitSimulationFailed;
    }
  }
  if (!failure.empty()) {
    std::cerr << "ehss_sim: " << (stop_signal() ? "stopped" : "simulation failed") << " after t = "
              << result.outcome.last_output_time << " s: " << failure << "; " << o.out << " was not touched\n";
    modes_file.reset();  // its temporary goes before the process dies of the signal
    if (const int signal_number = stop_signal()) die_of_signal(signal_number);
    return kExitSimulationFailed;
  }
  report_run(scenario, result, o.out);
  return 0;
}

int run_command_line(int argc, char** argv) {
  CLI::App app{"Simulate the single-rod electro-hydraulic servo system (thesis ch. 4) under\n"
               "adaptive backstepping with tuning functions; write the trace as CSV.",
               "ehss_sim"};
  app.set_version_flag("--version", std::string("ehss_sim ") + BACKSTEP_VERSION);
  RunCommand o;
  std::map<std::string, std::string> field_texts;  // by field key, as given
  add_field_flags(app, field_texts);
  add_run_flags(app, o);
  StudyCommand study;
  CLI::App* study_app = add_study_command(app, study);
  IdentifyCommand identify;
  CLI::App* identify_app = add_identify_command(app, identify);

  EhssScenario scenario;
  try {
    app.parse(argc, argv);
    if (*study_app) return run_study(study);
    if (*identify_app) return run_identify(identify);
    if (o.print_scenario && (!o.out.empty() || !o.modes_out.empty()))
      throw CLI::ValidationError("--print-scenario", "writes to stdout and runs nothing: drop --out and --modes");
    scenario = scenario_of(app, o, field_texts);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string message = e.what();
    for (char& ch : message)
      if (ch == '\n') ch = ' ';
    std::cerr << "ehss_sim: error: " << message << "\n";
    return kExitBadInput;
  }
  if (o.print_scenario) return print_scenario(scenario);
  if (o.out.empty()) o.out = std::string("ehss_") + (scenario.reference_case == EhssCase::step ? "step" : "sine") + ".csv";
  return run_scenario(scenario, o);
}

}  // namespace

// Every exit is 0, 2, 3 or 128 + signal: whatever escapes is reported in one line.
int main(int argc, char** argv) {
  // Messages echo the user's input: on the terminal it is shown escaped and cut to a readable
  // length. Never destroyed: std::cerr may be flushed after main returns.
  std::cerr.rdbuf(new ehss_sim::TerminalSafeBuffer(std::cerr.rdbuf()));
  try {
    return run_command_line(argc, argv);
  } catch (const std::bad_alloc&) {
    std::fputs("ehss_sim: error: out of memory\n", stderr);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ehss_sim: error: %s\n", ehss_sim::printable(e.what()).c_str());
  } catch (...) {
    std::fputs("ehss_sim: error: unexpected internal error\n", stderr);
  }
  return kExitSimulationFailed;
}
