// Integrates y' = -y with the installed package's CVODE wrapper (backstep::sim); exits 0 when
// y(1) = e^-1 to the tolerance.
#include <cmath>
#include <cstdio>

#include <Eigen/Core>

#include <backstep/sim/cvode_integrator.hpp>

int main() {
  using Vector = Eigen::Matrix<double, 1, 1>;
  backstep::sim::CvodeOptions options;
  auto decay = [](double, const Vector& y, Vector& ydot) {
    ydot = -y;
    return true;
  };
  auto integrator = backstep::sim::make_cvode_integrator<1>(decay, 0.0, Vector(1.0), options);
  Vector y;
  integrator.advance_to(1.0, y);
  const double error = std::abs(y(0) - std::exp(-1.0));
  std::printf("consumer_sim: y(1) = %.12f, error %.1e\n", y(0), error);
  return error < 1e-6 ? 0 : 1;
}
