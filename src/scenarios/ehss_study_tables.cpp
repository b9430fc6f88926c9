// The study's tables: the summary CSV and the Markdown tables of each part (docs/results.md,
// docs/sampled-data.md, docs/identification.md).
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
namespace {
std::string setting_label(const StudyRunResult& r) {
  const EhssSampling& sampling = r.run.scenario.sampling;
  std::string label = r.run.controller;
  if (r.run.controller != "pid") label += " (" + r.run.design + ")";
  label += sampling.sampled() ? ", " + format_number(sampling.sample_rate_hz / 1e3) + " kHz" : ", continuous";
  if (sampling.noise) label += ", noise";
  return label;
}
}  // namespace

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

namespace {
std::string number3(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", v);
  return text;
}
}  // namespace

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
    for (const auto& [controller, label, oracle] : kRigSettings) {
      const auto found = cells.find(controller);
      if (found == cells.end()) continue;
      const Cell& cell = found->second;
      const double median = median_of(controller);
      out << "| " << key.first << " | " << format_number(key.second / 1e3) << " kHz | " << label
          << " | " << cell.draws << " | " << cell.failures << " | "
          << (cell.max_errors.empty() ? "" : number3(sim::quantile(cell.max_errors, 0.5))) << " | "
          << (cell.max_errors.empty() ? "" : number3(sim::quantile(cell.max_errors, 1.0))) << " | "
          << (cell.rms_after_2s.empty() ? "" : number3(sim::quantile(cell.rms_after_2s, 0.5))) << " | "
          << number3(median / median_of("non-adaptive")) << " | " << number3(median / median_of(oracle)) << " |\n";
    }
  }
  out << "\nRatios compare the medians of max |e| (step) or of RMS e over t ≥ 2 s (sine). The rows set up to "
         "identify (the identifier's own reading, a filter trusting its pressure model) are measured against "
         "the oracle with that filter.\n";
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
    for (const char* name : ehss_sensor_names()) out << ' ' << name << " only |";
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
