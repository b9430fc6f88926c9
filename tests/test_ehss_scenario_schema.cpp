// The scenario schema: each field once, with a key, flag and keyword that are unique; the
// flag's text and the file's value round-trip; each field's rule is what refuses a bad value.
#include <array>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/scenarios/ehss_scenario_file.hpp"
#include "backstep/scenarios/ehss_scenario_schema.hpp"

namespace {

using namespace backstep::sim;

using namespace backstep::scenarios;

TEST(EhssScenarioSchema, KeysFlagsAndKeywordsAreEachUnique) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  const std::vector<EhssField> fields = ehss_scenario_fields(s);
  std::set<std::string> keys, flags;
  for (const EhssField& f : fields) {
    EXPECT_TRUE(keys.insert(f.key).second) << f.key;
    EXPECT_FALSE(f.help.empty()) << f.key;
    if (f.flag.empty()) continue;
    EXPECT_TRUE(flags.insert(f.flag).second) << f.flag;
    EXPECT_EQ(find_ehss_field_by_flag(fields, f.flag), &f);
    EXPECT_EQ(find_ehss_field_by_keyword(fields, f.keyword()), &f);
    EXPECT_EQ(f.keyword().find('-'), std::string::npos) << f.keyword();
    EXPECT_STREQ(ehss_flag_of_field(f.key), f.flag.c_str());
  }
  EXPECT_GE(flags.size(), 21u);  // ehss_sim's scenario flags
  EXPECT_EQ(find_ehss_field(fields, "no.such_key"), nullptr);
}

// A scenario unlike the defaults in every field a flag sets.
EhssScenario changed_scenario() {
  EhssScenario s = EhssScenario::defaults(EhssCase::sine);
  const std::vector<std::pair<const char*, const char*>> texts = {
      {"plant", "matched"},      {"controller", "dual"},       {"design", "modular"},
      {"gains", "1,2.5,3,4,5e1"}, {"gamma", "0.25"},           {"estimates", "true"},
      {"spool-limit", "0.004"},  {"sample-rate", "5000"},      {"delay-samples", "3"},
      {"noise", "on"},           {"noise-scale", "0.5"},       {"seed", "9223372036854775807"},
      {"sensors", "x_L,P_L,x_v,v_v"}, {"position-resolution", "0"}, {"integrator", "cvode"},
      {"duration", "0.5"},       {"output-step", "0.002"},     {"rtol", "1e-06"},
      {"atol", "1e-09"},         {"max-steps", "1000"},        {"sine-amplitude", "0.02"},
      {"sine-frequency", "10"}};
  const std::vector<EhssField> fields = ehss_scenario_fields(s);
  for (const auto& [flag, text] : texts) find_ehss_field_by_flag(fields, flag)->set_text(text);
  return s;
}

TEST(EhssScenarioSchema, AFlagsTextAndAFilesValueReadBackToTheSameField) {
  EhssScenario s = changed_scenario();
  const std::vector<EhssField> fields = ehss_scenario_fields(s);
  EhssScenario copy = EhssScenario::defaults(EhssCase::step);
  const std::vector<EhssField> copy_fields = ehss_scenario_fields(copy);
  for (std::size_t i = 0; i < fields.size(); ++i) {
    ASSERT_EQ(fields[i].key, copy_fields[i].key);
    copy_fields[i].set_text(fields[i].text());
    EXPECT_EQ(copy_fields[i].text(), fields[i].text()) << fields[i].key;
    EXPECT_EQ(copy_fields[i].toml(), fields[i].toml()) << fields[i].key;
  }
  EXPECT_EQ(find_ehss_field(fields, "controller.c")->text(), "1,2.5,3,4,50");
  EXPECT_EQ(find_ehss_field(fields, "sampling.sensors")->text(), "x_L,P_L,x_v,v_v");
  EXPECT_EQ(find_ehss_field(fields, "sampling.sensors")->toml(), "[\"x_L\", \"P_L\", \"x_v\", \"v_v\"]");
  EXPECT_EQ(find_ehss_field(fields, "controller.gamma")->toml(), "0.25");
  EXPECT_EQ(find_ehss_field(fields, "sampling.delay_samples")->toml(), "3");
  EXPECT_EQ(s.sampling.seed, 9223372036854775807ULL);
  // Through the file as well.
  std::ostringstream file;
  write_ehss_scenario(file, s);
  const EhssScenario read = parse_ehss_scenario(file.str(), "changed.toml").scenario;
  EhssScenario read_copy = read;
  const std::vector<EhssField> read_fields = ehss_scenario_fields(read_copy);
  for (std::size_t i = 0; i < fields.size(); ++i) EXPECT_EQ(read_fields[i].text(), fields[i].text()) << fields[i].key;
}

TEST(EhssScenarioSchema, TextIsReadOneWay) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  const std::vector<EhssField> fields = ehss_scenario_fields(s);
  const EhssField& rtol = *find_ehss_field_by_flag(fields, "rtol");
  for (const char* bad : {"0x10", "inf", " 1", "1e", "", "1e-400", "1e400", "1,2"})
    EXPECT_THROW(rtol.set_text(bad), EhssFieldError) << bad;
  const EhssField& steps = *find_ehss_field_by_flag(fields, "max-steps");
  steps.set_text("010");
  EXPECT_EQ(s.simulation.cvode.max_steps_per_output, 10);  // decimal, never octal
  for (const char* bad : {"1.5", "0", "-3", "99999999999999999999", "1e3"})
    EXPECT_THROW(steps.set_text(bad), EhssFieldError) << bad;
  EXPECT_THROW(find_ehss_field_by_flag(fields, "noise")->set_text("true"), EhssFieldError);
  EXPECT_THROW(find_ehss_field_by_flag(fields, "design")->set_text("Modular"), EhssFieldError);
  EXPECT_THROW(find_ehss_field_by_flag(fields, "sensors")->set_text("x_L,x_L"), EhssFieldError);
  EXPECT_THROW(find_ehss_field_by_flag(fields, "gains")->set_text("1,2,3,4"), EhssFieldError);
  find_ehss_field_by_flag(fields, "sensors")->set_text("all");
  EXPECT_EQ(s.sampling.sensors, (std::array<bool, 5>{true, true, true, true, true}));
  try {
    rtol.set_text("abc");
  } catch (const EhssFieldError& e) {
    EXPECT_EQ(e.key(), "simulation.cvode.relative_tolerance");
    EXPECT_STREQ(e.what(), "'abc' is not a number");
  }
}

// The value that breaks a field's rule: the first entry just outside it.
bool break_rule(const EhssField& field) {
  if (const auto* r = std::get_if<EhssRealValue>(&field.value)) {
    switch (r->rule) {
      case EhssRealRule::positive: r->data[0] = 0.0; return true;
      case EhssRealRule::non_negative: r->data[0] = -1e-3; return true;
      case EhssRealRule::at_least_one: r->data[0] = 0.999; return true;
      case EhssRealRule::fraction: r->data[0] = 1.0; return true;
      case EhssRealRule::any: r->data[0] = std::numeric_limits<double>::infinity(); return true;
    }
  }
  if (const auto* i = std::get_if<EhssIntegerValue>(&field.value)) {
    i->set(i->lo - 1);
    return true;
  }
  return false;
}

TEST(EhssScenarioSchema, EachFieldsRuleRefusesAValueJustOutsideItNamingTheField) {
  EhssScenario defaults = EhssScenario::defaults(EhssCase::step);
  const std::size_t count = ehss_scenario_fields(defaults).size();
  int broken = 0;
  for (std::size_t k = 0; k < count; ++k) {
    EhssScenario s = EhssScenario::defaults(EhssCase::step);
    const std::vector<EhssField> fields = ehss_scenario_fields(s);
    if (!break_rule(fields[k])) continue;
    ++broken;
    const auto problem = find_ehss_scenario_problem(s);
    ASSERT_TRUE(problem.has_value()) << fields[k].key;
    EXPECT_EQ(problem->field, fields[k].key) << problem->message;
    EXPECT_EQ(problem->message, fields[k].rule_problem().value_or("")) << fields[k].key;
  }
  EXPECT_GE(broken, 60);
}

TEST(EhssScenarioSchema, ArrayEntriesAreNumberedFromOne) {
  EhssScenario s = EhssScenario::defaults(EhssCase::step);
  s.c[2] = -1.0;
  const auto problem = find_ehss_scenario_problem(s);
  ASSERT_TRUE(problem.has_value());
  EXPECT_EQ(problem->field, "controller.c");
  EXPECT_EQ(problem->message, "entry 3 must be positive and finite, got -1");
}

}  // namespace
