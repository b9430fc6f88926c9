// The generated closed-form controllers (backstep_generate_controller, tests/CMakeLists.txt)
// against the dual-number path, TuningFunctionController, on the same plant description: every
// output within 1e-12 of the dual path's relative to max(1, |value|), at 1000 random states,
// estimates, times and (per test) random gains. And the controller class's refusals.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "backstep/codegen/generated_controller.hpp"
#include "backstep/ehss/fast_controller.hpp"
#include "backstep/reference.hpp"
#include "backstep/sim/sampled_controller.hpp"
#include "backstep/tuning_controller.hpp"
#include "test_plants.hpp"
#include "test_support.hpp"

#include "Chain2Law.hpp"
#include "Chain3Law.hpp"
#include "Chain4FullGammaLaw.hpp"
#include "Chain4Law.hpp"
#include "Chain5Law.hpp"
#include "Chain6Law.hpp"
#include "Chain4ModularLaw.hpp"
#include "EhssShapedLaw.hpp"
#include "EhssShapedOptionsLaw.hpp"
#include "FourthOrderUnknownLaw.hpp"
#include "FourthOrderUnknownOptionsLaw.hpp"
#include "GuardedPlantLaw.hpp"
#include "ThesisExampleLaw.hpp"
#include "guarded_plant.hpp"

namespace backstep {
namespace {

constexpr int kSamples = 1000;
// The bound. From n = 5 on the chain's law cancels so far that this is close to its
// own rounding (docs/generated-controller.md): n = 6 comes to 8e-13 here.
constexpr double kTolerance = 1e-12;

using test::random_spd;

// What a comparison draws: the law's options and where the states lie.
struct Draw {
  bool full_gamma = false;
  bool adaptation = true;    // false: Γ = 0, γ = 0 (the modular design's law)
  bool damping = false;      // random κ_w, κ_θ, κ_x in [0, 1], about a third of them 0
  bool bound_theta = false;  // finite bounds on Θ̂ (needs a diagonal Γ), estimates often on them
  bool bound_rho = false;    // finite bounds on ϱ̂
  double state_scale = 1.0;
};

// Random valid gains: c_i in [0.5, 2], γ_k in [0.5, 2], Γ random SPD (full) or positive
// diagonal, and the options the draw asks for. Bounds: Θ̂_j in [−a, b], a, b in [0.3, 1]; an
// estimate of b_k or 1/b_k in s_k·[0.5, 1.5].
template <class Controller>
typename Controller::Gains random_gains(std::mt19937_64& rng, const Draw& draw) {
  using Structure = StrictFeedbackStructure<typename Controller::PlantDescription>;
  std::uniform_real_distribution<double> gain(0.5, 2.0), unit(0.0, 1.0), side(0.3, 1.0);
  typename Controller::Gains g;
  for (int i = 0; i < Controller::n; ++i) g.c(i) = gain(rng);
  if (!draw.adaptation) {
    g.Gamma.setZero();
  } else if (draw.full_gamma) {
    g.Gamma = random_spd<Controller::q>(rng);
  } else {
    g.Gamma.setZero();
    for (int j = 0; j < Controller::q; ++j) g.Gamma(j, j) = gain(rng);
  }
  for (int k = 0; k < Controller::r; ++k) g.gamma(k) = draw.adaptation ? gain(rng) : 0.0;
  auto kappa = [&] { return unit(rng) < 0.3 ? 0.0 : unit(rng); };
  for (int i = 0; i < Controller::n && draw.damping; ++i) {
    g.kappa_w(i) = kappa();
    g.kappa_theta(i) = kappa();
    g.kappa_x(i) = kappa();
  }
  for (int j = 0; j < Controller::q && draw.bound_theta; ++j) {
    g.bounds.theta_min(j) = -side(rng);
    g.bounds.theta_max(j) = side(rng);
  }
  for (int i = 0; i < Controller::n; ++i) {
    const double s = Controller::PlantDescription::coefficient_sign[i];
    if (const int j = Structure::kBIndex[i]; j >= 0 && draw.bound_theta) {
      g.bounds.theta_min(j) = std::min(0.5 * s, 1.5 * s);
      g.bounds.theta_max(j) = std::max(0.5 * s, 1.5 * s);
    }
    if (const int k = Structure::kRhoIndex[i]; k >= 0 && draw.bound_rho) {
      g.bounds.rho_min(k) = std::min(0.5 * s, 1.5 * s);
      g.bounds.rho_max(k) = std::max(0.5 * s, 1.5 * s);
    }
  }
  return g;
}

// An estimate in [lower, upper]: with probability 0.3 each on a bound, else inside. Infinite
// bounds: `unbounded`.
double random_estimate(std::mt19937_64& rng, double lower, double upper, double unbounded) {
  if (!std::isfinite(lower) || !std::isfinite(upper)) return unbounded;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double pick = unit(rng);
  return pick < 0.3 ? lower : pick < 0.6 ? upper : lower + (upper - lower) * unit(rng);
}

// Did the projection set some rate to 0: an estimate on a bound whose output rate is 0?
template <class Bounds, class Theta, class Rho, class Output>
bool projection_acted(const Bounds& box, const Theta& theta_hat, const Rho& rho_hat, const Output& out) {
  for (int j = 0; j < theta_hat.size(); ++j)
    if (out.theta_hat_dot(j) == 0.0 && (theta_hat(j) == box.theta_min(j) || theta_hat(j) == box.theta_max(j)))
      return true;
  for (int k = 0; k < rho_hat.size(); ++k)
    if (out.rho_hat_dot(k) == 0.0 && (rho_hat(k) == box.rho_min(k) || rho_hat(k) == box.rho_max(k))) return true;
  return false;
}

// Worst |generated - dual| / max(1, |dual|) over every output at kSamples random points.
// `projected` (if given) counts the samples where the projection set some rate to 0.
template <class Law, class Plant, class Reference>
double worst_difference(const Plant& plant, const Reference& reference, const Draw& draw, unsigned seed,
                        int* projected = nullptr) {
  using Dual = TuningFunctionController<Plant, Reference>;
  using Generated = codegen::GeneratedController<Law, Plant, Reference>;
  std::mt19937_64 rng(seed);
  const auto gains = random_gains<Dual>(rng, draw);
  const Dual dual(plant, reference, gains);
  const Generated generated(plant, reference, gains);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> magnitude(0.5, 1.5);
  std::uniform_real_distribution<double> time(0.0, 5.0);
  double worst = 0.0;
  auto compare = [&worst](double g, double d) {
    EXPECT_TRUE(std::isfinite(g));
    worst = std::max(worst, std::abs(g - d) / std::max(1.0, std::abs(d)));
  };
  const auto& box = gains.bounds;
  if (projected) *projected = 0;
  for (int sample = 0; sample < kSamples; ++sample) {
    typename Dual::StateVector x;
    for (int i = 0; i < Dual::n; ++i) x(i) = draw.state_scale * u(rng);
    typename Dual::ThetaVector theta_hat;
    for (int j = 0; j < Dual::q; ++j) theta_hat(j) = random_estimate(rng, box.theta_min(j), box.theta_max(j), u(rng));
    // Estimates of b_k (the entries of Θ beyond θ) and ϱ_k keep the known sign.
    using Structure = StrictFeedbackStructure<Plant>;
    typename Dual::RhoVector rho_hat;
    for (int i = 0; i < Dual::n; ++i) {
      const double s = Plant::coefficient_sign[i];
      if (const int k = Structure::kRhoIndex[i]; k >= 0)
        rho_hat(k) = random_estimate(rng, box.rho_min(k), box.rho_max(k), s * magnitude(rng));
      if (const int j = Structure::kBIndex[i]; j >= 0)
        theta_hat(j) = random_estimate(rng, box.theta_min(j), box.theta_max(j), s * magnitude(rng));
    }
    const double t = time(rng);
    const auto d = dual.evaluate(x, theta_hat, rho_hat, t);
    const auto g = generated.evaluate(x, theta_hat, rho_hat, t);
    compare(g.u, d.u);
    for (int j = 0; j < Dual::q; ++j) compare(g.theta_hat_dot(j), d.theta_hat_dot(j));
    for (int k = 0; k < Dual::r; ++k) compare(g.rho_hat_dot(k), d.rho_hat_dot(k));
    for (int i = 0; i < Dual::n; ++i) compare(g.z(i), d.z(i));
    if (projected) *projected += projection_acted(box, theta_hat, rho_hat, d);
  }
  return worst;
}
template <class Law, class Plant, class Reference>
double worst_difference(const Plant& plant, const Reference& reference, bool full_gamma, unsigned seed,
                        double state_scale = 1.0) {
  Draw draw;
  draw.full_gamma = full_gamma;
  draw.state_scale = state_scale;
  return worst_difference<Law>(plant, reference, draw, seed);
}

void record(const char* name, double worst) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", worst);
  ::testing::Test::RecordProperty(name, text);
}

const SineReference kSine{1.0, 1.3, 0.2, 0.1};

TEST(GeneratedController, EqualsTheDualPathOnTheParametricChains) {
  const double worst[] = {
      worst_difference<backstep_generated::Chain2Law>(test::ParametricChain<2>{}, kSine, false, 2),
      worst_difference<backstep_generated::Chain3Law>(test::ParametricChain<3>{}, kSine, false, 3),
      worst_difference<backstep_generated::Chain4Law>(test::ParametricChain<4>{}, kSine, false, 4),
      worst_difference<backstep_generated::Chain5Law>(test::ParametricChain<5>{}, kSine, false, 5),
      worst_difference<backstep_generated::Chain6Law>(test::ParametricChain<6>{}, kSine, false, 6)};
  for (int k = 0; k < 5; ++k) {
    EXPECT_LE(worst[k], kTolerance) << "chain n = " << k + 2;
    record(("worst_relative_difference_n" + std::to_string(k + 2)).c_str(), worst[k]);
  }
}

TEST(GeneratedController, EqualsTheDualPathOnAChainWithFullGamma) {
  const double worst =
      worst_difference<backstep_generated::Chain4FullGammaLaw>(test::ParametricChain<4>{}, kSine, true, 40);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

TEST(GeneratedController, EqualsTheDualPathOnExample266) {
  const double worst =
      worst_difference<backstep_generated::ThesisExampleLaw>(test::ThesisExample{}, kSine, true, 266);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

// Unknown b3, b5 (positive), β3 = √(Ps − k x3), full Γ.
TEST(GeneratedController, EqualsTheDualPathOnTheEhssShapedPlant) {
  const double worst =
      worst_difference<backstep_generated::EhssShapedLaw>(test::EhssShaped{}, kSine, true, 5);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

// Unknown b1 (+), b2 (−), b4 (+), state-dependent β and φ everywhere, full Γ.
TEST(GeneratedController, EqualsTheDualPathOnTheFourthOrderPlantWithUnknownSigns) {
  const double worst = worst_difference<backstep_generated::FourthOrderUnknownLaw>(
      test::FourthOrderUnknown{}, kSine, true, 44);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

TEST(GeneratedController, EqualsTheDualPathOnAPlantThatBranches) {
  // Traced at x = 0, where x0 + 1 > 0: the states sampled keep to that branch.
  const double worst = worst_difference<backstep_generated::GuardedPlantLaw>(test::GuardedPlant{}, kSine,
                                                                             false, 9, 0.9);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

// The EHSS model with a committed law (ehss/detail/*_generated.hpp), at per-unit states of the
// model's range, estimates within ±30 % of nominal (or, where bounded, 0.3 each on a bound) and
// the sine reference of the model's units. `projected` as in worst_difference.
template <class Law>
double worst_ehss_difference(const ehss::FastController::Gains& gains, unsigned seed, int* projected = nullptr) {
  const ehss::ControllerModel model;
  std::mt19937_64 rng(seed);
  using Dual = TuningFunctionController<ehss::ControllerModel, AnyReference>;
  const AnyReference reference(SineReference{1.0, 1.0, 0.0, 0.0});
  const Dual dual(model, reference, gains);
  const codegen::GeneratedController<Law, ehss::ControllerModel, AnyReference> generated(model, reference, gains);
  const auto nominal = model.nominal_parameters();
  const auto& box = gains.bounds;
  std::uniform_real_distribution<double> u(-1.0, 1.0), time(0.0, 5.0);
  double worst = 0.0;
  auto compare = [&worst](double g, double d) { worst = std::max(worst, std::abs(g - d) / std::max(1.0, std::abs(d))); };
  if (projected) *projected = 0;
  for (int sample = 0; sample < kSamples; ++sample) {
    ehss::ControllerModel::State x;
    x << u(rng), 0.1 * u(rng), 0.3 * u(rng), u(rng), u(rng);
    auto theta_hat = nominal.extended_theta();
    for (int j = 0; j < 8; ++j)
      theta_hat(j) = random_estimate(rng, box.theta_min(j), box.theta_max(j), theta_hat(j) * (1.0 + 0.3 * u(rng)));
    auto rho_hat = nominal.rho();
    for (int k = 0; k < 3; ++k)
      rho_hat(k) = random_estimate(rng, box.rho_min(k), box.rho_max(k), rho_hat(k) * (1.0 + 0.3 * u(rng)));
    const double t = time(rng);
    const auto d = dual.evaluate(x, theta_hat, rho_hat, t);
    const auto g = generated.evaluate(x, theta_hat, rho_hat, t);
    compare(g.u, d.u);
    for (int j = 0; j < 8; ++j) compare(g.theta_hat_dot(j), d.theta_hat_dot(j));
    for (int k = 0; k < 3; ++k) compare(g.rho_hat_dot(k), d.rho_hat_dot(k));
    for (int i = 0; i < 5; ++i) compare(g.z(i), d.z(i));
    if (projected) *projected += projection_acted(box, theta_hat, rho_hat, d);
  }
  return worst;
}

TEST(GeneratedController, EqualsTheDualPathOnTheEhssModel) {
  std::mt19937_64 rng(14);
  const double worst = worst_ehss_difference<ehss::detail::TuningLaw>(
      random_gains<ehss::FastController::Generic>(rng, Draw{}), 14);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

// The robust design's committed law: normalized Γ and γ (as the EHSS scales them), random
// damping, each estimate in a box of ×/÷ 3 around its nominal value.
TEST(GeneratedController, EqualsTheDualPathOnTheEhssModelWithDampingAndProjection) {
  const auto nominal = ehss::ControllerModel{}.nominal_parameters();
  std::mt19937_64 rng(15);
  Draw draw;
  draw.damping = true;
  auto gains = random_gains<ehss::FastController::Generic>(rng, draw);
  const auto theta = nominal.extended_theta();
  const auto rho = nominal.rho();
  for (int j = 0; j < 8; ++j) {
    gains.Gamma(j, j) *= theta(j) * theta(j);
    gains.bounds.theta_min(j) = std::min(theta(j) / 3.0, theta(j) * 3.0);
    gains.bounds.theta_max(j) = std::max(theta(j) / 3.0, theta(j) * 3.0);
  }
  for (int k = 0; k < 3; ++k) {
    gains.gamma(k) *= rho(k) * rho(k);
    gains.bounds.rho_min(k) = std::min(rho(k) / 3.0, rho(k) * 3.0);
    gains.bounds.rho_max(k) = std::max(rho(k) / 3.0, rho(k) * 3.0);
  }
  int projected = 0;
  const double worst = worst_ehss_difference<ehss::detail::RobustTuningLaw>(gains, 15, &projected);
  EXPECT_LE(worst, kTolerance);
  EXPECT_GE(projected, kSamples / 4) << "the projection acted at too few states to test it";
  record("worst_relative_difference", worst);
  record("projected_samples", projected);
}

// The modular design's committed law: Γ = 0, γ = 0, random damping.
TEST(GeneratedController, EqualsTheDualPathOnTheEhssModelWithoutAdaptation) {
  std::mt19937_64 rng(16);
  Draw draw;
  draw.adaptation = false;
  draw.damping = true;
  const double worst =
      worst_ehss_difference<ehss::detail::ModularLaw>(random_gains<ehss::FastController::Generic>(rng, draw), 16);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

// Test plants' laws generated with DAMPING PROJECTION: with the options on (bounds on Θ̂ and ϱ̂
// with a diagonal Γ; on ϱ̂ alone with a full one) and off.
TEST(GeneratedController, EqualsTheDualPathWithDampingAndProjection) {
  Draw draw;
  draw.damping = draw.bound_theta = draw.bound_rho = true;
  int projected = 0;
  const double worst =
      worst_difference<backstep_generated::EhssShapedOptionsLaw>(test::EhssShaped{}, kSine, draw, 51, &projected);
  EXPECT_LE(worst, kTolerance);
  EXPECT_GE(projected, kSamples / 4) << "the projection acted at too few states to test it";
  Draw full;
  full.full_gamma = full.damping = full.bound_rho = true;
  int projected_full = 0;
  const double worst_full = worst_difference<backstep_generated::FourthOrderUnknownOptionsLaw>(
      test::FourthOrderUnknown{}, kSine, full, 52, &projected_full);
  EXPECT_LE(worst_full, kTolerance);
  EXPECT_GE(projected_full, kSamples / 4) << "the projection acted at too few states to test it";
  const double worst_off =
      worst_difference<backstep_generated::EhssShapedOptionsLaw>(test::EhssShaped{}, kSine, Draw{}, 53);
  EXPECT_LE(worst_off, kTolerance);
  record("worst_relative_difference", worst);
  record("worst_relative_difference_full_gamma", worst_full);
  record("worst_relative_difference_options_off", worst_off);
  record("projected_samples", projected);
  record("projected_samples_full_gamma", projected_full);
}

TEST(GeneratedController, EqualsTheDualPathWithoutAdaptation) {
  Draw draw;
  draw.adaptation = false;
  draw.damping = true;
  const double worst =
      worst_difference<backstep_generated::Chain4ModularLaw>(test::ParametricChain<4>{}, kSine, draw, 54);
  EXPECT_LE(worst, kTolerance);
  record("worst_relative_difference", worst);
}

// FastController takes the cheapest committed law that implements the gains.
TEST(GeneratedController, EhssFastControllerPicksTheLawOfTheGains) {
  const ehss::ControllerModel model;
  const AnyReference reference(SineReference{1.0, 1.0, 0.0, 0.0});
  ehss::FastController::Gains gains;
  gains.c.setConstant(10.0);
  gains.Gamma.setIdentity();
  gains.gamma.setOnes();
  using Law = ehss::FastController::Law;
  EXPECT_EQ(ehss::FastController(model, reference, gains).law(), Law::plain);
  gains.kappa_x(2) = 0.1;
  EXPECT_EQ(ehss::FastController(model, reference, gains).law(), Law::robust);
  gains.kappa_x(2) = 0.0;
  gains.bounds.theta_min(0) = -1.0;
  EXPECT_EQ(ehss::FastController(model, reference, gains).law(), Law::robust);
  gains.bounds.theta_min(0) = -std::numeric_limits<double>::infinity();
  gains.Gamma.setZero();
  gains.gamma.setZero();
  gains.kappa_x(2) = 0.1;
  EXPECT_EQ(ehss::FastController(model, reference, gains).law(), Law::modular);
}

// A model with other nominal parameters than the law's: FastController runs the dual path.
TEST(GeneratedController, EhssFastControllerFallsBackToTheDualPathForAnotherModel) {
  ehss::PhysicalParameters other = ehss::PhysicalParameters::thesis_table_4_2().nominal();
  other.mass_kg *= 1.5;
  const ehss::ControllerModel model(other, ehss::Scaling{});
  ehss::FastController::Gains gains;
  gains.c.setConstant(10.0);
  gains.Gamma.setIdentity();
  gains.gamma.setOnes();
  const AnyReference reference(SineReference{1.0, 1.0, 0.0, 0.0});
  const ehss::FastController fast(model, reference, gains);
  EXPECT_FALSE(fast.uses_generated_law());
  EXPECT_TRUE(ehss::FastController(ehss::ControllerModel{}, reference, gains).uses_generated_law());
  const TuningFunctionController<ehss::ControllerModel, AnyReference> dual(model, reference, gains);
  const ehss::ControllerModel::State x(0.1, 0.01, 0.02, -0.1, 0.2);
  const auto nominal = model.nominal_parameters();
  EXPECT_EQ(fast.evaluate(x, nominal.extended_theta(), nominal.rho(), 0.3).u,
            dual.evaluate(x, nominal.extended_theta(), nominal.rho(), 0.3).u);
}

template <class Law, class Plant>
codegen::GeneratedController<Law, Plant, SineReference> make(const Plant& plant,
    const typename TuningFunctionController<Plant, SineReference>::Gains& gains) {
  return codegen::GeneratedController<Law, Plant, SineReference>(plant, kSine, gains);
}

TuningFunctionController<test::EhssShaped, SineReference>::Gains valid_ehss_gains() {
  TuningFunctionController<test::EhssShaped, SineReference>::Gains gains;
  gains.c.setOnes();
  gains.Gamma.setIdentity();
  gains.gamma.setOnes();
  return gains;
}

TEST(GeneratedController, RefusesAPlantWithOtherConstants) {
  test::EhssShaped other;
  other.supply = 5.0;  // the law folded in supply = 4
  try {
    make<backstep_generated::EhssShapedLaw>(other, valid_ehss_gains());
    FAIL() << "accepted a plant the law was not generated for";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("beta_2"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(make<backstep_generated::EhssShapedLaw>(test::EhssShaped{}, valid_ehss_gains()));
}

TEST(GeneratedController, RefusesWhatOnlyTheGenericControllerImplements) {
  auto gains = valid_ehss_gains();
  gains.kappa_w(2) = 0.1;
  EXPECT_THROW(make<backstep_generated::EhssShapedLaw>(test::EhssShaped{}, gains), std::invalid_argument);
  gains = valid_ehss_gains();
  gains.bounds.rho_min(0) = 0.1;
  gains.bounds.rho_max(0) = 10.0;
  EXPECT_THROW(make<backstep_generated::EhssShapedLaw>(test::EhssShaped{}, gains), std::invalid_argument);
  gains = valid_ehss_gains();
  gains.c(1) = 0.0;  // as TuningFunctionController refuses it
  EXPECT_THROW(make<backstep_generated::EhssShapedLaw>(test::EhssShaped{}, gains), std::invalid_argument);
  // A law generated for a diagonal Γ refuses a full one; a full-Γ law takes both.
  TuningFunctionController<test::ParametricChain<4>, SineReference>::Gains chain;
  chain.c.setOnes();
  chain.Gamma.setIdentity();
  chain.Gamma(0, 1) = chain.Gamma(1, 0) = 0.2;
  EXPECT_THROW(make<backstep_generated::Chain4Law>(test::ParametricChain<4>{}, chain), std::invalid_argument);
  EXPECT_NO_THROW(make<backstep_generated::Chain4FullGammaLaw>(test::ParametricChain<4>{}, chain));
  // A law with the options takes them; a law without adaptation refuses nonzero rates.
  gains = valid_ehss_gains();
  gains.kappa_w(2) = 0.1;
  gains.bounds.rho_min(0) = 0.1;
  gains.bounds.rho_max(0) = 10.0;
  EXPECT_NO_THROW(make<backstep_generated::EhssShapedOptionsLaw>(test::EhssShaped{}, gains));
  chain.Gamma.setIdentity();
  chain.kappa_x(1) = 0.5;
  try {
    make<backstep_generated::Chain4ModularLaw>(test::ParametricChain<4>{}, chain);
    ADD_FAILURE() << "a law without adaptation accepted Gamma != 0";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("without adaptation"), std::string::npos) << e.what();
  }
  chain.Gamma.setZero();
  EXPECT_NO_THROW(make<backstep_generated::Chain4ModularLaw>(test::ParametricChain<4>{}, chain));
}

TEST(GeneratedController, ReportsLeavingTheTracedBranchInsteadOfAWrongValue) {
  TuningFunctionController<test::GuardedPlant, SineReference>::Gains gains;
  gains.c.setOnes();
  gains.Gamma.setIdentity();
  const auto controller = make<backstep_generated::GuardedPlantLaw>(test::GuardedPlant{}, gains);
  const Eigen::Vector3d inside(-0.5, 0.0, 0.0), outside(-1.5, 0.0, 0.0);
  const Eigen::Vector2d theta_hat(0.1, 0.2);
  EXPECT_NO_THROW(controller.evaluate(inside, theta_hat, {}, 0.0));
  try {
    controller.evaluate(outside, theta_hat, {}, 0.0);
    FAIL() << "evaluated outside the traced branch";
  } catch (const std::domain_error& e) {
    EXPECT_NE(std::string(e.what()).find("guard 1"), std::string::npos) << e.what();
  }
}

// The contract of evaluate() (test_evaluate_contract): an estimate of 1/b_k without its known
// sign and a result that is not finite are reported, as the dual path reports them.
TEST(GeneratedController, ReportsWhatTheDualPathReportsOutsideTheLawsDomain) {
  using Plant = test::FourthOrderUnknown;
  TuningFunctionController<Plant, SineReference>::Gains gains;
  gains.c.setOnes();
  gains.Gamma.setIdentity();
  gains.gamma.setOnes();
  const auto generated = make<backstep_generated::FourthOrderUnknownLaw>(Plant{}, gains);
  const TuningFunctionController<Plant, SineReference> dual(Plant{}, kSine, gains);
  const Eigen::Vector4d x(0.1, -0.2, 0.3, 0.05);
  const TuningFunctionController<Plant, SineReference>::ThetaVector theta_hat =
      TuningFunctionController<Plant, SineReference>::ThetaVector::Constant(0.5);
  const Eigen::Vector3d rho_hat(1.0, -1.0, 0.0);  // 1/b4 = 0
  for (const auto& evaluate : {std::function<void()>([&] { generated.evaluate(x, theta_hat, rho_hat, 0.0); }),
                               std::function<void()>([&] { dual.evaluate(x, theta_hat, rho_hat, 0.0); })}) {
    try {
      evaluate();
      ADD_FAILURE() << "evaluated with 1/b4 = 0";
    } catch (const std::domain_error& e) {
      EXPECT_NE(std::string(e.what()).find("the estimate of 1/b_4 is 0"), std::string::npos) << e.what();
    }
  }
  TuningFunctionController<test::ParametricChain<3>, SineReference>::Gains huge;
  huge.c << 1e300, 1.0, 1.0;
  huge.Gamma.setIdentity();
  const auto chain = make<backstep_generated::Chain3Law>(test::ParametricChain<3>{}, huge);
  try {
    chain.evaluate(Eigen::Vector3d(0.5, 0.0, 0.0), Eigen::Vector3d::Zero(), {}, 0.0);
    ADD_FAILURE() << "returned a non-finite u";
  } catch (const std::domain_error& e) {
    EXPECT_NE(std::string(e.what()).find("GeneratedController::evaluate: at t = 0 u is not finite"), std::string::npos)
        << e.what();
  }
}

// The sampled-data loop takes the generated controller as it takes the generic one.
TEST(GeneratedController, RunsInTheSampledLoopLikeTheDualPath) {
  using Plant = test::ParametricChain<3>;
  TuningFunctionController<Plant, SineReference>::Gains gains;
  gains.c.setConstant(2.0);
  gains.Gamma.setIdentity();
  using Dual = TuningFunctionController<Plant, SineReference>;
  using Generated = codegen::GeneratedController<backstep_generated::Chain3Law, Plant, SineReference>;
  sim::SampledTuningController<Dual> a(Dual(Plant{}, kSine, gains), Eigen::Vector3d::Zero(), {}, 1e-3);
  sim::SampledTuningController<Generated> b(Generated(Plant{}, kSine, gains), Eigen::Vector3d::Zero(), {}, 1e-3);
  const Eigen::Vector3d x(0.1, -0.2, 0.3);
  for (int k = 0; k < 100; ++k) {
    const double t = 1e-3 * k;
    const double ua = a.sample(t, x), ub = b.sample(t, x);
    ASSERT_NEAR(ub, ua, 1e-12 * std::max(1.0, std::abs(ua))) << "sample " << k;
  }
  EXPECT_LE((a.theta_hat() - b.theta_hat()).norm(), 1e-12);
}

}  // namespace
}  // namespace backstep
