// The generator: derive a plant's law (tuning_law.hpp), probe the plant, and write the header
// (emit_cpp.hpp). generator_main() is the command line of a generator program, one per plant:
// backstep_generate_controller() (cmake/BackstepGenerateController.cmake) compiles a two-line
// main that calls it with the user's plant class.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "backstep/codegen/emit_cpp.hpp"
#include "backstep/codegen/expression.hpp"
#include "backstep/codegen/tuning_law.hpp"
#include "backstep/strict_feedback.hpp"

namespace backstep::codegen {

/// β_i, φ_i of `plant` in double at a few fixed states near 0 (those where the plant throws or
/// returns non-finite values are left out).
template <class Plant>
PlantProbes probe_plant(const Plant& plant) {
  constexpr int n = Plant::n, p = Plant::p;
  PlantProbes probes;
  for (int k = 0; k < 4; ++k) {
    std::array<double, n> x{};
    for (int i = 0; i < n; ++i) x[i] = 0.05 * std::sin(1.3 * (i + 1) + 2.1 * k) * (k + 1);
    std::vector<double> values;
    try {
      for (int i = 0; i < n; ++i) values.push_back(plant.template beta<double>(i, x));
      for (int i = 0; i < n; ++i) {
        const std::array<double, p> phi = plant.template phi<double>(i, x);
        values.insert(values.end(), phi.begin(), phi.end());
      }
    } catch (const std::exception&) {
      continue;
    }
    bool finite = true;
    for (double v : values) finite = finite && std::isfinite(v);
    if (!finite) continue;
    probes.states.emplace_back(x.begin(), x.end());
    probes.values.push_back(values);
  }
  return probes;
}

/// The header text for `plant`, and what it took.
struct GeneratedHeader {
  std::string text;
  EmitStatistics stats;
  double derive_seconds = 0.0;
};

template <class Plant>
GeneratedHeader generate_header(const Plant& plant, const LawOptions& options, const HeaderSpec& spec) {
  const auto start = std::chrono::steady_clock::now();
  Graph graph;
  const Graph::Scope scope(graph);
  const LawExpressions law = derive_tuning_law(graph, plant, options);
  GeneratedHeader out;
  out.derive_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::ostringstream text;
  out.stats = emit_header(text, graph, law, probe_plant(plant), spec);
  out.text = text.str();
  return out;
}

namespace detail {

/// What a generator's command line asks for.
struct GeneratorCommand {
  std::string output, namespace_name, struct_name;
  LawOptions options;
  bool check = false;
};

// "x0,x1,...": n finite numbers, or why not.
inline std::optional<std::string> parse_trace_state(const std::string& text, int n, std::vector<double>& state) {
  std::stringstream list(text);
  std::string item;
  while (std::getline(list, item, ',')) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || !std::isfinite(v)) return "--trace-state: '" + item + "' is not a finite number";
    state.push_back(v);
  }
  if (state.size() != static_cast<std::size_t>(n))
    return "--trace-state needs " + std::to_string(n) + " numbers (the plant's n)";
  return std::nullopt;
}

// The command of argv, or the problem with it.
inline std::optional<std::string> parse_generator_command(int argc, char** argv, int n, GeneratorCommand& command) {
  for (int k = 1; k < argc; ++k) {
    const std::string arg = argv[k];
    std::string text;
    auto value = [&](std::string& into) {
      if (k + 1 >= argc) return false;
      into = argv[++k];
      return true;
    };
    if (arg == "--output") {
      if (!value(command.output)) return std::string("--output needs a file name");
    } else if (arg == "--namespace") {
      if (!value(command.namespace_name)) return std::string("--namespace needs a name");
    } else if (arg == "--name") {
      if (!value(command.struct_name)) return std::string("--name needs a name");
    } else if (arg == "--gamma") {
      if (!value(text) || (text != "diagonal" && text != "full")) return std::string("--gamma takes diagonal or full");
      command.options.full_gamma = text == "full";
    } else if (arg == "--trace-state") {
      if (!value(text)) return std::string("--trace-state needs n comma-separated numbers");
      if (auto problem = parse_trace_state(text, n, command.options.trace_state)) return problem;
    } else if (arg == "--damping") {
      command.options.damping = true;
    } else if (arg == "--projection") {
      command.options.projection = true;
    } else if (arg == "--no-adaptation") {
      command.options.adaptation = false;
    } else if (arg == "--check") {
      command.check = true;
    } else {
      return "unknown argument '" + arg + "'";
    }
  }
  if (command.output.empty() || command.namespace_name.empty() || command.struct_name.empty())
    return std::string("--output, --namespace and --name are required");
  return std::nullopt;
}

// Writes `text` to `path` when its content differs (or, checking, compares them): the exit
// status of generator_main.
inline int write_or_check(const std::string& program, const std::string& path, const std::string& text, bool check,
                          const char* plant_name) {
  std::string existing;
  {
    std::ifstream in(path, std::ios::binary);
    if (in) existing.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  if (existing == text) return 0;
  if (check) {
    std::cerr << program << ": " << path << " differs from the law generated from " << plant_name
              << " (regenerate it)\n";
    return 1;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) {
    std::cerr << program << ": cannot write " << path << "\n";
    return 1;
  }
  return 0;
}

}  // namespace detail

/// Command line of a generator program for one plant class:
///     <program> --output FILE --namespace NS --name STRUCT [--gamma diagonal|full]
///               [--damping] [--projection] [--no-adaptation] [--trace-state x0,x1,...] [--check]
/// (--damping, --projection, --no-adaptation: LawOptions::damping, projection, !adaptation)
/// Writes FILE (only when its content changes), or with --check compares it and fails when it
/// differs. Exit status: 0 done, 1 FILE differs (--check) or cannot be written, 2 bad usage or
/// the derivation failed. `plant_name` is the class's name, for the header's comment.
template <class Plant>
int generator_main(int argc, char** argv, const Plant& plant, const char* plant_name) {
  const std::string program = argc > 0 ? argv[0] : "backstep_codegen";
  detail::GeneratorCommand command;
  if (const auto problem = detail::parse_generator_command(argc, argv, Plant::n, command)) {
    std::cerr << program << ": " << *problem << "\nusage: " << program
              << " --output FILE --namespace NS --name STRUCT [--gamma diagonal|full]"
                 " [--damping] [--projection] [--no-adaptation] [--trace-state x0,x1,...] [--check]\n";
    return 2;
  }
  GeneratedHeader header;
  try {
    header = generate_header(plant, command.options,
                             HeaderSpec{command.namespace_name, command.struct_name, plant_name});
  } catch (const std::exception& e) {
    std::cerr << program << ": deriving the law of " << plant_name << " failed: " << e.what() << "\n";
    return 2;
  }
  if (const int status = detail::write_or_check(program, command.output, header.text, command.check, plant_name))
    return status;
  if (command.check) return 0;
  std::cerr << program << ": " << plant_name << ": " << header.stats.operations << " operations ("
            << header.stats.graph_nodes << " graph nodes), derived in " << header.derive_seconds
            << " s -> " << command.output << "\n";
  return 0;
}

}  // namespace backstep::codegen
