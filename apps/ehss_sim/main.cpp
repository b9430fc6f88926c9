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
#include "backstep/scenarios/ehss_simulation.hpp"
#include "backstep/scenarios/ehss_study.hpp"
#include "backstep/scenarios/example_266.hpp"
#include "backstep/sim/trace.hpp"
#include "terminal_text.hpp"

namespace {

using backstep::sim::ControllerPath;
using backstep::sim::EhssCase;
using backstep::sim::EhssPlantKind;
using backstep::sim::EhssScenario;

constexpr int kExitBadInput = 2;
constexpr int kExitSimulationFailed = 3;  // also a write error or an internal error

// Limits (docs/cli.md): those of a run's rows (about 430 bytes each, so the default is ~4.3 GB),
// samples, γ, the delay and the seed are the library's (ehss_simulation.hpp); here the threads
// and robustness draws of the study (each draw is six runs whose results, ~2 KB each, are held
// until the summary).
using backstep::sim::kDefaultMaxRows;
using backstep::sim::kMaxRowsLimit;
constexpr int kMaxJobs = 256;
constexpr int kMaxDraws = 10'000;

// ---- Validators -----------------------------------------------------------------------------
// CLI11 prefixes their messages with the flag's name: "--rtol: must be positive, got 0".
// Every option uses one of them, so a value that is really the next flag ("--out --case") is
// refused as a missing value.

std::string missing_value(const std::string& text) { return "is missing its value (next came " + text + ")"; }
bool looks_like_flag(const std::string& text) { return text.rfind("--", 0) == 0; }

// Numbers are read one way on every flag, as a scenario file (TOML) writes them: decimal, no
// spaces, an optional sign; a real may have a fraction and an exponent. Neither strtod's hex,
// "inf" and leading spaces nor strtoll's base prefixes get through, and the validators hand
// CLI11 the number rewritten canonically, so that its own conversion cannot read it otherwise
// ("010" is ten, never eight).
bool is_decimal_integer(const std::string& text) {
  std::size_t i = text.size() > 0 && (text[0] == '-' || text[0] == '+') ? 1 : 0;
  if (i == text.size()) return false;
  for (; i < text.size(); ++i)
    if (!std::isdigit(static_cast<unsigned char>(text[i]))) return false;
  return true;
}

bool is_decimal_real(const std::string& text) {
  std::size_t i = text.size() > 0 && (text[0] == '-' || text[0] == '+') ? 1 : 0;
  const auto digits = [&] {
    const std::size_t start = i;
    while (i < text.size() && std::isdigit(static_cast<unsigned char>(text[i]))) ++i;
    return i - start;
  };
  std::size_t mantissa = digits();
  if (i < text.size() && text[i] == '.') {
    ++i;
    mantissa += digits();
  }
  if (mantissa == 0) return false;
  if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    if (i < text.size() && (text[i] == '-' || text[i] == '+')) ++i;
    if (digits() == 0) return false;
  }
  return i == text.size();
}

// The number in `text`, or a message saying why it is not one (std::nullopt: OK).
std::optional<std::string> parse_real(const std::string& text, double& value) {
  if (looks_like_flag(text)) return missing_value(text);
  if (text.empty()) return std::string("is empty, expected a number");
  if (!is_decimal_real(text)) return "'" + text + "' is not a number";
  char* end = nullptr;
  errno = 0;
  value = std::strtod(text.c_str(), &end);
  // strtod's ERANGE: an overflow to ±inf or an underflow to 0 or a subnormal, which would
  // otherwise silently change meaning (--gamma 1e-400 would be 0: no adaptation).
  if (errno == ERANGE) return "is out of range, got " + text + " (beyond what a double holds)";
  return std::nullopt;
}

// The shortest text that reads back as exactly `value`.
std::string canonical_text(double value) {
  char text[32];
  return std::string(text, std::to_chars(text, text + sizeof text, value).ptr);
}

enum class Sign { positive, non_negative, any };

// A finite real number: positive, >= 0, or any.
CLI::Validator real_number(Sign sign) {
  return CLI::Validator(
      [sign](std::string& text) -> std::string {
        double value = 0.0;
        if (const auto error = parse_real(text, value)) return *error;
        if (sign == Sign::positive && !(value > 0.0)) return "must be positive, got " + text;
        if (sign == Sign::non_negative && !(value >= 0.0)) return "must be >= 0, got " + text;
        text = canonical_text(value);
        return {};
      },
      sign == Sign::positive ? "POSITIVE" : sign == Sign::non_negative ? "NON-NEGATIVE" : "NUMBER");
}

// A decimal integer in [lo, hi] (unsigned: up to 2^64 - 1 when hi is given as such).
CLI::Validator integer_in(long long lo, unsigned long long hi) {
  const bool positive = lo == 1 && hi == static_cast<unsigned long long>(LLONG_MAX);
  const std::string range =
      positive ? "a positive integer" : "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        if (looks_like_flag(text)) return missing_value(text);
        if (!is_decimal_integer(text)) return "must be " + range + ", got '" + text + "'";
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

// "x_L,P_L,x_v" or "all": the library's parse_ehss_sensors judges it.
CLI::Validator sensor_list() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        try {
          (void)backstep::sim::parse_ehss_sensors(text);
        } catch (const std::invalid_argument& e) {
          return e.what();
        }
        return {};
      },
      "");
}

// For new flags too: kPositive (rates, limits), kNonNegative (noise levels), integer_in(lo, hi)
// (counts, delays), kText (names, choices; before CLI::IsMember).
const CLI::Validator kPositive = real_number(Sign::positive);
const CLI::Validator kNonNegative = real_number(Sign::non_negative);
const CLI::Validator kReal = real_number(Sign::any);
const CLI::Validator kText = string_value();

// "--gains 100,100,50,50,50": exactly five positive finite numbers.
std::vector<double> parse_gains(const std::string& text) {
  std::vector<double> gains;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    double value = 0.0;
    if (const auto error = parse_real(item, value)) throw CLI::ValidationError("--gains", *error);
    if (!(value > 0.0)) throw CLI::ValidationError("--gains", "every gain must be positive and finite, got " + item);
    gains.push_back(value);
  }
  if (gains.size() != 5 || (!text.empty() && text.back() == ','))
    throw CLI::ValidationError("--gains", "expected exactly 5 comma-separated gains c1,...,c5, got '" + text + "'");
  return gains;
}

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

struct Options {
  std::string reference_case = "step";
  double duration_s = 0.0;  // 0: the case's default
  std::string gains = "100,100,50,50,50";
  double gamma = 1.0;
  std::string plant = "real";
  std::string controller = "closed-form";
  double relative_tolerance = 1e-8;
  double absolute_tolerance = 1e-10;
  double output_step_s = 1e-3;
  long max_steps = 500000;
  long long max_rows = kDefaultMaxRows;
  long long max_samples = backstep::sim::kDefaultMaxSamples;
  std::string out;
  double sample_rate_hz = 0.0;
  std::string noise = "off";
  double noise_scale = 1.0;
  std::uint64_t seed = 0;
  int delay_samples = 0;
  double spool_limit_m = 0.0;
  std::string modes_out;
  std::string design = "thesis";
  std::string sensors = "x_L,P_L,x_v";
  double position_resolution_m = 1e-6;
  std::string integrator = "arkode";
  std::string estimates = "identified";
  std::string scenario_path;
  bool print_scenario = false;
};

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

int run_study(const StudyCommand& command) {
  namespace fs = std::filesystem;
  using namespace backstep::sim;
  if (command.rig) return run_rig_study(command);
  const fs::path dir(command.out);
  const auto progress = study_progress;
  const std::vector<StudyRun> design_runs = design_study_runs();
  const std::vector<StudyRun> sampled_runs =
      command.skip_sampled ? std::vector<StudyRun>{} : sampled_study_runs(command.long_study);
  std::vector<fs::path> outputs{dir / "summary.csv", dir / "summary.md", dir / "example266.csv",
                                CsvTraceFile::partial_path(dir / "example266.csv"), dir / "sampled.csv",
                                dir / "sampled.md", dir / "noise.csv", dir / "noise.md"};
  if (command.draws > 0) outputs.insert(outputs.end(), {dir / "robustness.csv", dir / "robustness.md"});
  for (const auto* runs : {&design_runs, &sampled_runs})
    for (const StudyRun& run : *runs)
      if (run.keep_trace)
        outputs.insert(outputs.end(), {dir / (run.name + ".csv"), CsvTraceFile::partial_path(dir / (run.name + ".csv"))});
  if (!prepare_study_folder(dir, outputs)) return kExitBadInput;
  install_signal_handlers();  // before any trace's temporary exists
  int write_failures = 0;
  auto write = [&write_failures](auto writer, const std::vector<StudyRunResult>& results, const fs::path& path) {
    try {
      writer(results, path);
    } catch (const std::exception& e) {
      ++write_failures;
      std::cerr << "\nehss_sim study: error: " << e.what() << "\n";
    }
  };
  auto interrupted = [] {
    if (const int signal_number = stop_signal()) {
      std::cerr << "\nehss_sim study: interrupted by " << signal_name(signal_number)
                << "; the traces of the runs in progress are kept as partial files\n";
      die_of_signal(signal_number);
    }
  };
  std::fprintf(stderr, "ehss_sim study: design runs\n");
  const std::vector<StudyRunResult> design = run_study_runs(design_runs, dir, command.jobs, progress);
  interrupted();
  write(write_summary_csv, design, dir / "summary.csv");
  write(write_summary_markdown, design, dir / "summary.md");
  std::vector<StudyRunResult> robustness;
  if (command.draws > 0) {
    std::fprintf(stderr, "ehss_sim study: robustness, %d plants within ±20 %% of Table 4.2\n", command.draws);
    const int sampled_draws =
        std::min(command.draws, command.sampled_draws >= 0 ? command.sampled_draws : (command.long_study ? 100 : 20));
    robustness = run_study_runs(robustness_runs(command.draws, command.seed, 0.2, sampled_draws), dir,
                                command.jobs, progress);
    interrupted();
    write(write_summary_csv, robustness, dir / "robustness.csv");
    write(write_robustness_markdown, robustness, dir / "robustness.md");
  }
  if (!command.skip_sampled) {
    std::fprintf(stderr, "ehss_sim study: sampled data, rates %s kHz and continuous, noise off and on\n",
                 command.long_study ? "1-100" : "1, 5, 20");
    const std::vector<StudyRunResult> sampled =
        run_study_runs(sampled_runs, dir, command.jobs, progress);
    interrupted();
    write(write_summary_csv, sampled, dir / "sampled.csv");
    write(write_sampled_markdown, sampled, dir / "sampled.md");
    std::fprintf(stderr, "ehss_sim study: the robust and modular designs' noise scale at 5 kHz\n");
    const std::vector<StudyRunResult> noise = run_study_runs(noise_scale_runs(), dir, command.jobs, progress);
    interrupted();
    write(write_summary_csv, noise, dir / "noise.csv");
    write(write_noise_markdown, noise, dir / "noise.md");
  }
  std::string example_failure;
  try {
    CsvTraceFile example(dir / "example266.csv");
    std::string failure;
    try {
      const SimulationOutcome outcome = run_example_266(20.0, example);
      failure = outcome.completed ? "" : outcome.failure;
    } catch (const std::exception& e) {
      failure = e.what();
    }
    example_failure = finish_trace(example, failure);
  } catch (const std::exception& e) {
    example_failure = e.what();
  }
  interrupted();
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
void write_modes(const backstep::sim::EhssRunResult& result, backstep::sim::CsvTraceFile& file) {
  file.header({"t", "fastest_rad_s", "fastest_damping", "euler_max_period_s", "limiting_re_rad_s",
               "limiting_im_rad_s", "growing_modes", "sampled_max_period_s"});
  const backstep::sim::EhssModeSample* euler = nullptr;
  const backstep::sim::EhssModeSample* sampled = nullptr;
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

int run_command_line(int argc, char** argv) {
  CLI::App app{"Simulate the single-rod electro-hydraulic servo system (thesis ch. 4) under\n"
               "adaptive backstepping with tuning functions; write the trace as CSV.",
               "ehss_sim"};
  app.set_version_flag("--version", std::string("ehss_sim ") + BACKSTEP_VERSION);
  Options o;
  app.add_option("--case", o.reference_case, "Reference: step (0.1 m, 6th-order prefilter) or sine (0.1 sin t m)")
      ->check(kText)->check(CLI::IsMember({"step", "sine"}))->capture_default_str();
  app.add_option("--duration", o.duration_s, "Simulated time in s (default: 2 for step, 10 for sine)")
      ->transform(kPositive);
  app.add_option("--gains", o.gains, "Gains c1,...,c5 (1/s), comma-separated")->check(kText)->capture_default_str();
  app.add_option("--gamma", o.gamma, "Adaptation rate γ: Γ = γ diag(Θ_nom²), γ_k = γ ϱ_k,nom²; 0 = no adaptation")
      ->transform(kReal)->capture_default_str();  // its range is the scenario's rule
  app.add_option("--plant", o.plant, "real: thesis plant (sgn(x_v) orifice); matched: exactly the controller's model class")
      ->check(kText)->check(CLI::IsMember({"real", "matched"}))->capture_default_str();
  app.add_option("--controller", o.controller, "closed-form (generated, fast) or dual (generic dual-number core)")
      ->check(kText)->check(CLI::IsMember({"closed-form", "dual"}))->capture_default_str();
  app.add_option("--rtol", o.relative_tolerance, "Relative tolerance of the integrators (CVODE; ARKODE between samples)")->transform(kPositive)->capture_default_str();
  app.add_option("--atol", o.absolute_tolerance, "Absolute tolerance of the integrators (per-unit states)")->transform(kPositive)->capture_default_str();
  app.add_option("--output-step", o.output_step_s, "Output grid step in s")->transform(kPositive)->capture_default_str();
  app.add_option("--max-steps", o.max_steps, "Integrator step limit between two output times")
      ->transform(integer_in(1, LONG_MAX))->capture_default_str();
  app.add_option("--max-rows", o.max_rows, "Refuse a run that would write more rows (~430 bytes each)")
      ->transform(integer_in(1, kMaxRowsLimit))->capture_default_str();
  app.add_option("--max-samples", o.max_samples, "Refuse a sampled run that would take more samples")
      ->transform(integer_in(1, backstep::sim::kMaxSamplesLimit))->capture_default_str();
  app.add_option("--out", o.out, "Output CSV path (default: ehss_<case>.csv); only a regular file (or a link to one) is replaced")
      ->check(kText);
  app.add_option("--sample-rate", o.sample_rate_hz,
                 "Run the controller sampled at this rate (Hz), zero-order hold, estimates updated "
                 "by forward Euler at the samples; 0 = continuous (the controller inside the ODE)")
      ->transform(kNonNegative)->capture_default_str();
  app.add_option("--noise", o.noise, "Sensor noise of a sampled run: off, or on (σ: x_L 1 um, v_L 1 mm/s, "
                 "P_L 0.1 % of P_s, x_v 1 um, v_v 1 mm/s; scaled by --noise-scale)")
      ->check(kText)->check(CLI::IsMember({"off", "on"}))->capture_default_str();
  app.add_option("--noise-scale", o.noise_scale, "Factor on the default noise's σ")
      ->transform(kNonNegative)->capture_default_str();
  app.add_option("--seed", o.seed, "Seed of the sensor noise (an integer 0 .. 2^63-1)")
      ->transform(integer_in(0, backstep::sim::kMaxSeed))->capture_default_str();
  app.add_option("--delay-samples", o.delay_samples,
                 "Computation delay of a sampled run: u computed at t_k is applied from t_{k+D}")
      ->transform(integer_in(0, backstep::sim::kMaxDelaySamples))->capture_default_str();
  app.add_option("--design", o.design,
                 "thesis: the thesis' normalized adaptation (works only as an ODE); robust: rates from the "
                 "sampled-data mode analysis, projection, nonlinear damping, Kalman-filtered measurements; "
                 "modular (sampled runs): a least-squares identifier at the sample rate beside a law that "
                 "treats the estimates as inputs (the design that survives sampling, noise and ±20 % plants)")
      ->check(kText)->check(CLI::IsMember({"thesis", "robust", "modular"}))->capture_default_str();
  app.add_option("--modes", o.modes_out,
                 "Linearize the continuous loop (the modular design: its sampled law, estimates held) every "
                 "10 ms of the run and write its modes to this CSV "
                 "(fastest mode, the largest sample period an explicit update keeps stable)")
      ->check(kText);
  app.add_option("--spool-limit", o.spool_limit_m, "Saturate the spool command at ±M metres (absent: none)")
      ->transform(kPositive);
  app.add_option("--sensors", o.sensors,
                 "States a sampled controller reads, comma-separated from x_L,v_L,P_L,x_v,v_v, or all; the "
                 "Kalman filter estimates the rest")
      ->check(kText)->check(sensor_list())->capture_default_str();
  app.add_option("--position-resolution", o.position_resolution_m,
                 "Resolution of the position sensor in m (an encoder's count; 0 = none), sampled runs")
      ->transform(kNonNegative)->capture_default_str();
  app.add_option("--integrator", o.integrator,
                 "What integrates the rig between two samples (sampled runs): arkode (ARKODE's one-step "
                 "explicit Runge-Kutta method) or cvode (CVODE's BDF, restarted at every sample)")
      ->check(kText)->check(CLI::IsMember({"arkode", "cvode"}))->capture_default_str();
  app.add_option("--estimates", o.estimates,
                 "The modular design's parameters: identified (its identifier), or true (the oracle baseline: "
                 "the law reads the rig's true parameters, nothing adapts)")
      ->check(kText)->check(CLI::IsMember({"identified", "true"}))->capture_default_str();

  app.add_option("--scenario", o.scenario_path,
                 "Read the scenario from this TOML file (docs/scenario-files.md): rig, nominal model, design, "
                 "reference, simulation settings; the flags given here override it")
      ->check(kText);
  app.add_flag(
      "--print-scenario", o.print_scenario,
      "Write the scenario (the defaults, then --scenario, then the flags) as a commented TOML file to "
      "stdout instead of running it");

  StudyCommand study;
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
                      "Only the study of the rig as a drive has it: the modular design (adapting, γ = 0, the oracle) "
                      "and PID on --draws plants at 5 and 2 kHz with sensors x_L, P_L, x_v, and the sensor sets at "
                      "1-10 kHz (rig.csv, rig.md, sensors.md)");
  study_app->add_flag("--long", study.long_study,
                      "The long study: sample rates 1, 2, 5, 10, 20, 50, 100 kHz (default 1, 5, 20) and 100 "
                      "sampled robustness draws");

  IdentifyCommand identify;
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

  EhssScenario scenario;
  try {
    app.parse(argc, argv);
    if (*study_app) return run_study(study);
    if (*identify_app) return run_identify(identify);
    if (o.print_scenario && (!o.out.empty() || !o.modes_out.empty()))
      throw CLI::ValidationError("--print-scenario", "writes to stdout and runs nothing: drop --out and --modes");
    const auto given = [&app](const char* flag) { return app.count(flag) > 0; };
    const std::optional<EhssCase> flag_case =
        given("--case") ? std::optional<EhssCase>(o.reference_case == "step" ? EhssCase::step : EhssCase::sine)
                        : std::nullopt;
    // The file sets the defaults, then every flag given explicitly wins.
    std::optional<backstep::sim::EhssScenarioFile> file;
    if (!o.scenario_path.empty()) {
      try {
        file = backstep::sim::read_ehss_scenario_file(o.scenario_path, flag_case);
      } catch (const backstep::sim::EhssScenarioFileError& e) {
        throw CLI::ValidationError("--scenario", e.what());
      }
      scenario = file->scenario;
    } else {
      scenario = EhssScenario::defaults(flag_case.value_or(EhssCase::step));
    }
    if (given("--duration")) scenario.simulation.duration_s = o.duration_s;
    if (given("--output-step")) scenario.simulation.output_step_s = o.output_step_s;
    if (given("--gains")) {
      const std::vector<double> gains = parse_gains(o.gains);
      std::copy(gains.begin(), gains.end(), scenario.c.begin());
    }
    if (given("--gamma")) scenario.gamma = o.gamma;
    if (given("--plant")) scenario.plant = o.plant == "real" ? EhssPlantKind::real : EhssPlantKind::matched;
    if (given("--controller"))
      scenario.controller_path = o.controller == "dual" ? ControllerPath::dual_numbers : ControllerPath::closed_form;
    if (given("--design"))
      scenario.design = o.design == "robust"    ? backstep::sim::EhssDesign::robust
                        : o.design == "modular" ? backstep::sim::EhssDesign::modular
                                                : backstep::sim::EhssDesign::thesis;
    if (given("--rtol")) scenario.simulation.cvode.relative_tolerance = o.relative_tolerance;
    if (given("--atol")) scenario.simulation.cvode.absolute_tolerance = o.absolute_tolerance;
    if (given("--max-steps")) scenario.simulation.cvode.max_steps_per_output = o.max_steps;
    if (given("--sample-rate")) scenario.sampling.sample_rate_hz = o.sample_rate_hz;
    if (given("--noise")) scenario.sampling.noise = o.noise == "on";
    if (given("--noise-scale")) scenario.sampling.noise_scale = o.noise_scale;
    if (given("--seed")) scenario.sampling.seed = o.seed;
    if (given("--delay-samples")) scenario.sampling.delay_samples = o.delay_samples;
    if (given("--spool-limit")) scenario.spool_command_limit_m = o.spool_limit_m;
    if (given("--sensors")) scenario.sampling.sensors = backstep::sim::parse_ehss_sensors(o.sensors);
    if (given("--position-resolution")) scenario.sampling.position_resolution_m = o.position_resolution_m;
    if (given("--integrator"))
      scenario.sampling.integrator = o.integrator == "cvode" ? backstep::sim::PieceIntegrator::cvode
                                                             : backstep::sim::PieceIntegrator::arkode;
    if (given("--estimates"))
      scenario.estimates = o.estimates == "true" ? backstep::sim::EhssEstimates::truth
                                                 : backstep::sim::EhssEstimates::identified;
    if (!o.modes_out.empty()) scenario.modes_interval_s = backstep::sim::kModesInterval_s;
    if (const auto rows = backstep::sim::find_row_limit_problem(scenario, o.max_rows))
      throw CLI::ValidationError("--max-rows", *rows);
    if (const auto samples = backstep::sim::find_sample_limit_problem(scenario, o.max_samples))
      throw CLI::ValidationError("--max-samples", *samples);
    // The library's own refusal, named by the flag that set the field, else by the file.
    if (const auto problem = backstep::sim::find_ehss_scenario_problem(scenario)) {
      const char* option = backstep::sim::ehss_option_for_field(problem->field);
      const std::string flag = option != nullptr ? std::string("--") + option : std::string();
      if (!flag.empty() && given(flag.c_str())) throw CLI::ValidationError(flag, problem->message);
      if (file) throw CLI::ValidationError("--scenario", file->where(problem->field) + ": " + problem->message);
      throw CLI::ValidationError(problem->field, problem->message);
    }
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
  if (o.print_scenario) {
    std::signal(SIGXFSZ, SIG_IGN);  // a file size limit: EFBIG and exit 3, not death by signal
    backstep::sim::write_ehss_scenario(std::cout, scenario);
    std::cout.flush();
    if (!std::cout) {
      std::cerr << "ehss_sim: error: --print-scenario: writing to stdout failed\n";
      return kExitSimulationFailed;
    }
    return 0;
  }
  const std::string case_name = scenario.reference_case == EhssCase::step ? "step" : "sine";
  if (o.out.empty()) o.out = "ehss_" + case_name + ".csv";

  if (const auto clash = find_output_clash(o.out, o.modes_out, o.scenario_path)) {
    std::cerr << "ehss_sim: error: " << *clash << "\n";
    return kExitBadInput;
  }
  install_signal_handlers();  // before the temporary exists: a signal must never leave it behind
  std::unique_ptr<backstep::sim::CsvTraceFile> file, modes_file;
  try {
    file = std::make_unique<backstep::sim::CsvTraceFile>(o.out);
  } catch (const std::exception& e) {
    std::cerr << "ehss_sim: error: --out: " << e.what() << "\n";
    return kExitBadInput;
  }
  if (!o.modes_out.empty()) {
    try {
      modes_file = std::make_unique<backstep::sim::CsvTraceFile>(o.modes_out);
    } catch (const std::exception& e) {
      std::cerr << "ehss_sim: error: --modes: " << e.what() << "\n";
      return kExitBadInput;
    }
  }

  backstep::sim::EhssRunResult result;
  std::string failure;
  try {
    result = backstep::sim::run_ehss_simulation(scenario, *file);
    if (!result.outcome.completed) failure = result.outcome.failure;
  } catch (const std::invalid_argument& e) {
    std::cerr << "ehss_sim: error: " << e.what() << "\n";
    return kExitBadInput;  // nothing was written; the temporary file is removed with `file`
  } catch (const std::exception& e) {
    failure = e.what();  // the header could not be written
  }
  failure = finish_trace(*file, failure);
  if (!failure.empty()) {
    std::cerr << "ehss_sim: " << (backstep::sim::stop_signal() ? "stopped" : "simulation failed") << " after t = "
              << result.outcome.last_output_time << " s: " << failure << "; " << o.out << " was not touched\n";
    modes_file.reset();  // its temporary goes before the process dies of the signal
    if (const int signal_number = backstep::sim::stop_signal()) die_of_signal(signal_number);
    return kExitSimulationFailed;
  }
  if (modes_file) {
    try {
      write_modes(result, *modes_file);
    } catch (const std::exception& e) {
      std::cerr << "ehss_sim: error: --modes: " << e.what() << "\n";
      modes_file.reset();
      if (const int signal_number = backstep::sim::stop_signal()) die_of_signal(signal_number);
      return kExitSimulationFailed;
    }
  }
  const auto& stats = result.outcome.statistics;
  const char* design = scenario.design == backstep::sim::EhssDesign::robust    ? "robust design"
                       : scenario.design == backstep::sim::EhssDesign::modular ? "modular design"
                                                                               : "thesis design";
  const std::string controller_label =
      scenario.controller_kind == backstep::sim::EhssControllerKind::pid
          ? std::string("PID controller")
          : std::string(design) + (result.generated_law ? " (closed form)" : " (dual-number core)");
  const bool arkode = scenario.sampling.sampled() &&
                      scenario.sampling.integrator == backstep::sim::PieceIntegrator::arkode;
  std::fprintf(stderr,
               "ehss_sim: %s case, %s plant, %s: %ld rows -> %s\n"
               "  max|e| = %.3e m, rms e = %.3e m, |e(end)| = %.3e m, peak |u| = %.3e m\n"
               "  %s: %ld steps, %ld rhs evaluations, %ld Jacobians; wall %.2f s\n",
               case_name.c_str(), scenario.plant == EhssPlantKind::real ? "real" : "matched",
               controller_label.c_str(), result.rows,
               ehss_sim::printable(o.out).c_str(), result.max_abs_error_m, result.rms_error_m, result.final_abs_error_m,
               result.peak_abs_u_m, arkode ? "ARKODE" : "CVODE", stats.steps, stats.total_rhs_calls(), stats.jacobian_evaluations,
               result.wall_time_s);
  if (!result.estimates.empty()) {
    std::fputs("  estimates at the end (per unit): value ± σ [the rig's value]\n", stderr);
    for (const auto& e : result.estimates)
      std::fprintf(stderr, "    %-6s %+.5e ± %.2e [%+.5e]%s\n", e.name.c_str(), e.value, e.sd, e.truth,
                   e.at_bound ? " on its bound" : "");
  }
  return 0;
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
