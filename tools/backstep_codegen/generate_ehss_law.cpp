// Generator of include/backstep/ehss/detail/tuning_law_generated.hpp: the EHSS controller's law
// derived from the controller model's own plant description (ehss/model.hpp) at its default
// (thesis) nominal parameters and scaling. The ctest GeneratedCode.EhssLawIsUpToDate runs it
// with --check; the target regenerate_ehss_law rewrites the header.
#include "backstep/codegen/generator.hpp"
#include "backstep/ehss/model.hpp"

int main(int argc, char** argv) {
  return backstep::codegen::generator_main(argc, argv, backstep::ehss::ControllerModel{},
                                           "backstep::ehss::ControllerModel (default nominal, Scaling{})");
}
