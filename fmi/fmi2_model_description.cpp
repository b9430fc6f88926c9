// modelDescription.xml and the GUID, written from the slave's own variable table: the binary
// and its description cannot disagree on a name, a type or a value reference.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <sstream>
#include <string>

#include "backstep/fmi/slave.hpp"

namespace backstep::fmi {
namespace {

std::string xml_escaped(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

// xs:double's spelling: INF and -INF for the infinities (an unbounded estimate's bound).
std::string real_text(double value) {
  if (std::isinf(value)) return value > 0 ? "INF" : "-INF";
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

const char* causality_name(Causality causality) {
  switch (causality) {
    case Causality::parameter: return "parameter";
    case Causality::input: return "input";
    case Causality::output: return "output";
  }
  return "?";
}

const char* type_element(VariableType type) {
  switch (type) {
    case VariableType::real: return "Real";
    case VariableType::integer: return "Integer";
    case VariableType::boolean: return "Boolean";
    case VariableType::string: return "String";
  }
  return "?";
}

// The start value as the model description writes it (outputs have none: they are calculated).
std::string start_text(const Variable& v) {
  switch (v.type) {
    case VariableType::real: return real_text(v.get_real());
    case VariableType::integer: return std::to_string(v.get_integer());
    case VariableType::boolean: return v.get_boolean() ? "true" : "false";
    case VariableType::string: return v.get_string();
  }
  return {};
}

std::string scalar_variable(const Variable& v, std::size_t value_reference) {
  std::ostringstream out;
  out << "    <ScalarVariable name=\"" << xml_escaped(v.name) << "\" valueReference=\"" << value_reference
      << "\" description=\"" << xml_escaped(v.description) << "\" causality=\"" << causality_name(v.causality)
      << "\" variability=\""
      << (v.causality == Causality::parameter ? "fixed" : v.causality == Causality::input ? "continuous" : "discrete")
      << '"';
  if (v.causality == Causality::parameter) out << " initial=\"exact\"";
  if (v.causality == Causality::output) out << " initial=\"calculated\"";
  out << ">\n      <" << type_element(v.type);
  if (v.type == VariableType::integer) out << " min=\"" << v.integer_min << "\" max=\"" << v.integer_max << '"';
  if (v.causality != Causality::output) out << " start=\"" << xml_escaped(start_text(v)) << '"';
  out << "/>\n    </ScalarVariable>\n";
  return out.str();
}

}  // namespace

std::string model_guid(const ModelInfo& info, const Slave& defaults) {
  // FNV-1a, 64 bits, twice (two seeds) for a 128-bit id written as a GUID.
  std::uint64_t a = 14695981039346656037ull, b = 1099511628211ull * 31;
  auto feed = [&](const std::string& text) {
    for (const unsigned char c : text + '\n') {
      a = (a ^ c) * 1099511628211ull;
      b = (b ^ c) * 1099511628211ull + 0x9e3779b97f4a7c15ull;
    }
  };
  feed(info.model_identifier);
  for (const Variable& v : defaults.variables()) {
    feed(v.name);
    feed(type_element(v.type));
    feed(causality_name(v.causality));
    if (v.causality != Causality::output) feed(start_text(v));
  }
  char text[48];
  std::snprintf(text, sizeof text, "{%08x-%04x-%04x-%04x-%012llx}", static_cast<unsigned>(a >> 32),
                static_cast<unsigned>((a >> 16) & 0xffff), static_cast<unsigned>(a & 0xffff),
                static_cast<unsigned>(b >> 48), static_cast<unsigned long long>(b & 0xffffffffffffull));
  return text;
}

std::string model_description_xml(const ModelInfo& info, const Slave& defaults) {
  const std::vector<Variable>& variables = defaults.variables();
  std::ostringstream out;
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"" << info.model_identifier << "\" guid=\""
      << model_guid(info, defaults) << "\" description=\"" << xml_escaped(info.description)
      << "\" generationTool=\"backstep\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">\n"
      << "  <CoSimulation modelIdentifier=\"" << info.model_identifier
      << "\" canHandleVariableCommunicationStepSize=\"false\" canInterpolateInputs=\"false\""
         " canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\""
         " canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>\n"
      << "  <DefaultExperiment startTime=\"0\" stepSize=\"" << real_text(info.default_step_s) << "\"/>\n"
      << "  <ModelVariables>\n";
  for (std::size_t i = 0; i < variables.size(); ++i) out << scalar_variable(variables[i], i);
  out << "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n";
  std::ostringstream unknowns;
  for (std::size_t i = 0; i < variables.size(); ++i)
    if (variables[i].causality == Causality::output) unknowns << "      <Unknown index=\"" << i + 1 << "\"/>\n";
  out << unknowns.str() << "    </Outputs>\n    <InitialUnknowns>\n"
      << unknowns.str() << "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n";
  return out.str();
}

}  // namespace backstep::fmi
