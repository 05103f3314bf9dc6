#include "test_support.h"

#include <cstdlib>
#include <filesystem>
#include <stdexcept>

namespace sar::test {

std::string SourceDir() {
  const char* d = std::getenv("SAR_SOURCE_DIR");
  return d ? d : ".";
}

std::string OutputDir() {
  const char* d = std::getenv("SAR_TEST_OUTPUT_DIR");
  const std::string dir = d ? d : "test_output";
  std::filesystem::create_directories(dir);
  return dir;
}

std::string AssimpModel(const std::string& relative) {
  const std::string path = "/usr/share/assimp/models/" + relative;
  if (!std::filesystem::exists(path)) {
    throw std::runtime_error(path + " is missing: run ./setup.sh (package assimp-testmodels)");
  }
  return path;
}

}  // namespace sar::test
