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
  // ctest sets SAR_TEST_OUTPUT_DIR to the build folder's test_output/. A test binary run by hand
  // writes into the system's temporary folder instead: never into the source tree.
  const char* d = std::getenv("SAR_TEST_OUTPUT_DIR");
  const std::string dir =
      d && *d ? std::string(d) : (std::filesystem::temp_directory_path() / "sar_test_output").string();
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
