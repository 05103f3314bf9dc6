#pragma once
// Helpers shared by tests: where the sources are, where to write test output.

#include <string>

namespace sar::test {

/// The project's source folder (CTest sets SAR_SOURCE_DIR).
std::string SourceDir();
/// A folder for images and files a test writes (actual/diff images); created on demand. Under
/// ctest it is the build folder's test_output/, by hand the system's temporary folder: never the sources.
std::string OutputDir();
/// A Debian-packaged model from assimp-testmodels (real files written by other tools).
std::string AssimpModel(const std::string& relative);

}  // namespace sar::test
