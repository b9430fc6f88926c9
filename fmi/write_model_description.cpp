// Writes an FMU's modelDescription.xml from the slave it is linked with (the build packs it
// beside the binary).   write_model_description OUTPUT.xml   exits 1 if the file cannot be written.
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>

#include "backstep/fmi/slave.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUTPUT.xml\n", argv[0]);
    return 2;
  }
  try {
    const std::string xml =
        backstep::fmi::model_description_xml(backstep::fmi::model_info(), *backstep::fmi::make_slave());
    std::ofstream out(argv[1], std::ios::binary | std::ios::trunc);
    out << xml;
    out.close();
    if (!out) {
      std::fprintf(stderr, "%s: cannot write %s\n", argv[0], argv[1]);
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[0], e.what());
    return 1;
  }
  return 0;
}
