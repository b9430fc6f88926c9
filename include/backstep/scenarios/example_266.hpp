// The closed loop of the thesis example (2.66) under the generic controller, for Figs 2.1-2.3:
// a1 = 1, a2 = 2, c = [1, 1], Γ = I, x(0) = 0, θ̂(0) = 0, y_r = sin 2t.
#pragma once

#include "backstep/sim/simulate.hpp"
#include "backstep/sim/trace.hpp"

namespace backstep::scenarios {

/// Columns: t, y_r, x1, x2, u, e, z1, z2, V, Q, theta1_hat, theta2_hat.
sim::SimulationOutcome run_example_266(double duration_s, sim::TraceSink& sink);

}  // namespace backstep::scenarios
