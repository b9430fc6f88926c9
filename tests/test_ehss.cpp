// The EHSS application: the physical plant, the controller's model and its parameter map, and
// the closed-form controller against the generic dual-number controller.
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "backstep/ehss/fast_controller.hpp"
#include "backstep/ehss/model.hpp"
#include "backstep/ehss/plant.hpp"
#include "backstep/lyapunov.hpp"
#include "backstep/reference.hpp"
#include "backstep/tuning_controller.hpp"

namespace backstep::ehss {
namespace {

const PhysicalParameters kTable = PhysicalParameters::thesis_table_4_2();

TEST(EhssPlant, RestWithZeroCommandIsAnEquilibrium) {
  const Plant plant(kTable, PlantOptions::real());
  const PhysicalState dx = plant.derivative(PhysicalState::Zero(), 0.0);
  EXPECT_EQ(dx.norm(), 0.0);
}

TEST(EhssPlant, HeldSpoolAtPressureBalanceIsAnEquilibrium) {
  // At rest with P_L chosen so that leakage equals valve flow, and u = x_v: nothing moves
  // except the load, whose force S P_L is balanced by nothing (no spring): check Ṗ_L = 0 only.
  const Plant plant(kTable, PlantOptions::real());
  const double spool = 2e-6;  // m
  // Solve C x_v √(P_s - P_L) = C_tm P_L for P_L by fixed point iteration.
  double pressure = 0.0;
  for (int k = 0; k < 200; ++k)
    pressure = kTable.flow_gain_m2_per_s_sqrt_pa * spool *
               std::sqrt(kTable.supply_pressure_pa - pressure) / kTable.leakage_m3_per_s_pa;
  const PhysicalState x(0.0, 0.0, pressure, spool, 0.0);
  const PhysicalState dx = plant.derivative(x, spool);
  EXPECT_NEAR(dx(2), 0.0, 1e-6 * pressure);
  EXPECT_EQ(dx(3), 0.0);
  EXPECT_EQ(dx(4), 0.0);
  EXPECT_NEAR(dx(1), kTable.ram_area_m2 * pressure / kTable.mass_kg, 1e-9);
}

TEST(EhssPlant, OrificeFlowIsSymmetricUnderReversalAndSwitchesWithTheSpoolSign) {
  const Plant real(kTable, PlantOptions::real());
  const Plant matched(kTable, PlantOptions::matched());
  const double C = kTable.flow_gain_m2_per_s_sqrt_pa, Ps = kTable.supply_pressure_pa;
  for (double spool : {1e-4, 5e-4, 1e-3}) {
    for (double pressure : {-5e6, 0.0, 3e6}) {
      EXPECT_DOUBLE_EQ(real.load_flow_m3_s(spool, pressure), -real.load_flow_m3_s(-spool, -pressure));
      EXPECT_NEAR(real.load_flow_m3_s(spool, pressure), C * spool * std::sqrt(Ps - pressure), 1e-15);
      EXPECT_NEAR(real.load_flow_m3_s(-spool, pressure), -C * spool * std::sqrt(Ps + pressure), 1e-15);
      // The matched plant keeps the x_v > 0 branch for both signs (the model's class).
      EXPECT_NEAR(matched.load_flow_m3_s(-spool, pressure), -C * spool * std::sqrt(Ps - pressure), 1e-15);
    }
  }
  // 1 mm at 21 MPa: ≈ 41 L/min.
  EXPECT_NEAR(real.load_flow_m3_s(1e-3, 0.0) * 60e3, 41.2, 0.1);
}

TEST(EhssPlant, FlowStaysFiniteWithFiniteSlopeAtAndBeyondSupplyPressure) {
  const Plant plant(kTable, PlantOptions::real());
  const double Ps = kTable.supply_pressure_pa, h = 1.0;  // Pa
  // The steepest slope of the regularized orifice: 1.25 C x_v / √δ, δ = 1e-4 P_s.
  const double bound = 1.25 * kTable.flow_gain_m2_per_s_sqrt_pa * 1e-3 / std::sqrt(1e-4 * Ps);
  for (double pressure : {Ps - 1.0, Ps, Ps + 1.0, 1.2 * Ps}) {
    const double q = plant.load_flow_m3_s(1e-3, pressure);
    const double slope = (plant.load_flow_m3_s(1e-3, pressure + h) - plant.load_flow_m3_s(1e-3, pressure - h)) / (2 * h);
    EXPECT_TRUE(std::isfinite(q));
    EXPECT_TRUE(std::isfinite(slope));
    EXPECT_LE(std::abs(slope), 1.001 * bound);
  }
  EXPECT_LT(plant.load_flow_m3_s(1e-3, 1.2 * Ps), 0.0);  // flow reverses past the supply
}

TEST(EhssPlant, SpoolStrokeLimitSaturatesTheFlow) {
  PlantOptions options;
  options.spool_stroke_limit_m = 5e-4;
  const Plant plant(kTable, options);
  EXPECT_DOUBLE_EQ(plant.load_flow_m3_s(2e-3, 1e5), plant.load_flow_m3_s(5e-4, 1e5));
}

TEST(EhssModel, MatchedPlantInModelCoordinatesIsExactlyTheStrictFeedbackForm) {
  // The parameter map and the coordinate change, checked against each other: the physical
  // matched plant, seen in the model's coordinates, is ẋ = strict-feedback form with true Θ.
  const ControllerModel model(kTable.nominal(), Scaling{});
  const Plant plant(kTable, PlantOptions::matched());
  const auto truth = model.parameters_of(kTable);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int sample = 0; sample < 100; ++sample) {
    const PhysicalState x(0.1 * u(rng), 0.5 * u(rng), 5e6 * u(rng), 1e-3 * u(rng), 0.1 * u(rng));
    const double command = 1e-3 * u(rng);
    const ControllerModel::State from_plant =
        model.to_model(plant.derivative(x, command));
    const ControllerModel::State from_form = strict_feedback_vector_field(
        model, truth, model.to_model(x), command / model.scaling().spool_m);
    for (int i = 0; i < 5; ++i)
      EXPECT_NEAR(from_plant(i), from_form(i), 1e-12 * (1.0 + std::abs(from_form(i)))) << i;
  }
}

TEST(EhssModel, NominalParametersAreTheThesisStarSet) {
  const PhysicalParameters star = kTable.nominal();
  EXPECT_DOUBLE_EQ(star.ram_area_m2, 0.9 * 0.002);
  EXPECT_DOUBLE_EQ(star.total_volume_m3, 0.9 * 0.001);
  EXPECT_DOUBLE_EQ(star.bulk_modulus_pa, 1.1 * 700e6);
  EXPECT_DOUBLE_EQ(star.mass_kg, 0.8 * 3.3);
  EXPECT_DOUBLE_EQ(star.flow_gain_m2_per_s_sqrt_pa, 0.9 * 1.5e-4);  // w* = 0.9 w: area gradient
  EXPECT_DOUBLE_EQ(star.valve_frequency_rad_s, 255.0);
  EXPECT_DOUBLE_EQ(star.valve_damping, 1.1 * 0.6);
  EXPECT_DOUBLE_EQ(star.leakage_m3_per_s_pa, 0.8 * kTable.leakage_m3_per_s_pa);
  const ControllerModel model(star, Scaling{});
  // The controller's own b2 is 1: it forms x3 with its own S*/m*.
  EXPECT_DOUBLE_EQ(model.nominal_parameters().b(0), 1.0);
  EXPECT_NEAR(model.parameters_of(kTable).b(0), 0.8 / 0.9, 1e-15);
}

TEST(EhssModel, BetaRejectsLoadPressureAtSupplyWithAClearError) {
  const ControllerModel model(kTable.nominal(), Scaling{});
  const PhysicalState at_supply(0, 0, kTable.supply_pressure_pa, 0, 0);
  const ControllerModel::State x = model.to_model(at_supply);
  const std::array<double, 5> xs{x(0), x(1), x(2), x(3), x(4)};
  try {
    (void)model.beta(2, xs);
    FAIL() << "no error";
  } catch (const ModelDomainError& error) {
    EXPECT_NE(std::string(error.what()).find("load pressure"), std::string::npos);
  }
  EXPECT_THROW(model.check_domain(x), ModelDomainError);
  const ControllerModel::State below = model.to_model(PhysicalState(0, 0, 0.99 * kTable.supply_pressure_pa, 0, 0));
  EXPECT_NO_THROW(model.check_domain(below));
  EXPECT_NEAR(model.beta(2, std::array<double, 5>{0, 0, below(2), 0, 0}), 0.1, 1e-12);
}

// ---- the closed-form controller against the generic one ----

class EhssControllers : public ::testing::TestWithParam<int> {};

TEST_P(EhssControllers, ClosedFormEqualsDualNumbersAtRandomStates) {
  const bool step = GetParam() == 0;
  const ControllerModel model(kTable.nominal(), Scaling{});
  const AnyReference reference = step ? AnyReference(FilteredStepReference(1.0, 52.3, 6))
                                      : AnyReference(SineReference{1.0, 1.0, 0.0, 0.0});
  const auto nominal = model.nominal_parameters();
  std::mt19937_64 rng(step ? 7 : 8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  FastController::Gains gains;
  gains.c << 100, 100, 50, 50, 50;
  gains.Gamma = nominal.extended_theta().cwiseAbs2().asDiagonal();
  gains.gamma = nominal.rho().cwiseAbs2();
  // Random gains too, so no coefficient of the law hides behind a default.
  for (int i = 0; i < 5; ++i) gains.c(i) *= 1.0 + 0.5 * u(rng);
  for (int j = 0; j < 8; ++j) gains.Gamma(j, j) *= 1.0 + 0.5 * u(rng);
  const TuningFunctionController<ControllerModel, AnyReference> generic(model, reference, gains);
  const FastController fast(model, reference, gains);
  // Outputs flattened as [u, dΘ̂/dt (8), dϱ̂/dt (3), z (5)]. Each difference is judged
  // relative to max(|generic|, RMS of that output over the samples): the law is a sum of terms
  // that cancel (early in the step y_r^(5) ~ 1e8 per unit while u ~ 1), so a bare relative
  // error near a small value would measure the cancellation, not the implementation.
  constexpr int kOutputs = 17;
  auto flatten = [](const FastController::Output& o) {
    std::array<double, kOutputs> f{};
    f[0] = o.u;
    for (int j = 0; j < 8; ++j) f[1 + j] = o.theta_hat_dot(j);
    for (int k = 0; k < 3; ++k) f[9 + k] = o.rho_hat_dot(k);
    for (int i = 0; i < 5; ++i) f[12 + i] = o.z(i);
    return f;
  };
  std::vector<std::array<double, kOutputs>> generic_outputs, fast_outputs;
  for (int sample = 0; sample < 1000; ++sample) {
    ControllerModel::State x;
    x << u(rng), 0.1 * u(rng), 0.3 * u(rng), u(rng), u(rng);
    auto theta_hat = nominal.extended_theta();
    for (int j = 0; j < 8; ++j) theta_hat(j) *= 1.0 + 0.3 * u(rng);
    auto rho_hat = nominal.rho();
    for (int k = 0; k < 3; ++k) rho_hat(k) *= 1.0 + 0.3 * u(rng);
    const double t = step ? 0.5 * (1.0 + u(rng)) : 5.0 * (1.0 + u(rng));
    generic_outputs.push_back(flatten(generic.evaluate(x, theta_hat, rho_hat, t)));
    fast_outputs.push_back(flatten(fast.evaluate(x, theta_hat, rho_hat, t)));
  }
  std::array<double, kOutputs> rms{};
  for (const auto& g : generic_outputs)
    for (int k = 0; k < kOutputs; ++k) rms[k] += g[k] * g[k] / generic_outputs.size();
  double worst = 0.0;
  for (std::size_t sample = 0; sample < generic_outputs.size(); ++sample) {
    for (int k = 0; k < kOutputs; ++k) {
      const double g = generic_outputs[sample][k], f = fast_outputs[sample][k];
      ASSERT_TRUE(std::isfinite(f)) << "sample " << sample << " output " << k;
      worst = std::max(worst, std::abs(f - g) / std::max(std::abs(g), std::sqrt(rms[k])));
    }
  }
  EXPECT_LE(worst, 1e-12);
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", worst);
  RecordProperty("worst_relative_difference", text);
}
INSTANTIATE_TEST_SUITE_P(StepAndSine, EhssControllers, ::testing::Values(0, 1),
                         [](const ::testing::TestParamInfo<int>& info) {
                           return std::string(info.param == 0 ? "step" : "sine");
                         });

// c = 1, Γ = I, γ = 1: valid gains whose values do not matter to the test.
FastController::Gains unit_gains() {
  FastController::Gains gains;
  gains.c.setOnes();
  gains.Gamma.setIdentity();
  gains.gamma.setOnes();
  return gains;
}

TEST(EhssFastController, RejectsFullGammaAndInvalidGains) {
  const ControllerModel model(kTable.nominal(), Scaling{});
  const FastController::Gains gains = unit_gains();
  EXPECT_NO_THROW(FastController(model, ConstantReference{}, gains));
  auto full = gains;
  full.Gamma(0, 1) = full.Gamma(1, 0) = 0.1;
  EXPECT_THROW(FastController(model, ConstantReference{}, full), std::invalid_argument);
  auto bad = gains;
  bad.c(4) = -1.0;
  EXPECT_THROW(FastController(model, ConstantReference{}, bad), std::invalid_argument);
}

TEST(EhssFastController, ReportsTheModelDomainInsteadOfNaN) {
  const ControllerModel model(kTable.nominal(), Scaling{});
  const FastController fast(model, ConstantReference{}, unit_gains());
  const auto x = model.to_model(PhysicalState(0, 0, 1.01 * kTable.supply_pressure_pa, 0, 0));
  EXPECT_THROW(fast.evaluate(x, model.nominal_parameters().extended_theta(), model.nominal_parameters().rho(), 0.0),
               ModelDomainError);
}

}  // namespace
}  // namespace backstep::ehss
