// The generic core in one include: dual numbers, plant description, references, the
// tuning-function controller, its estimate bounds and its Lyapunov function, and the parameter
// identifier of the modular design. The EHSS application lives under backstep/ehss/, the CVODE
// simulation layer under backstep/sim/.
#pragma once

#include "backstep/dual.hpp"
#include "backstep/lyapunov.hpp"
#include "backstep/parameter_identifier.hpp"
#include "backstep/projection.hpp"
#include "backstep/reference.hpp"
#include "backstep/strict_feedback.hpp"
#include "backstep/tuning_controller.hpp"
