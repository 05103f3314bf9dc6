#pragma once
// Sub-commands of `sar`. Each adds itself to the app and runs when parsed; Run() returns the
// exit status and lets sar::InputError escape (main prints it and exits 1).

#include <CLI/CLI.hpp>

namespace sar::app {

/// Exit statuses of `sar` (docs/development.md). Commands return 0 or kExitIncomplete; main maps
/// exceptions to the others.
inline constexpr int kExitOk = 0;
inline constexpr int kExitInputError = 1;   ///< bad input: a file, key or device (sar::InputError)
inline constexpr int kExitBug = 2;          ///< a broken precondition inside sar (sar::CheckError)
inline constexpr int kExitIncomplete = 3;   ///< ran, but the lesson or scan did not complete
inline constexpr int kExitOutOfMemory = 4;  ///< std::bad_alloc
inline constexpr int kExitUnexpected = 5;   ///< any other exception (OpenCV, PCL, the standard library)

class Command {
 public:
  virtual ~Command() = default;
  virtual int Run() = 0;
  CLI::App* cli = nullptr;
};

std::unique_ptr<Command> AddRenderCommand(CLI::App& app);
std::unique_ptr<Command> AddSimCommand(CLI::App& app);
std::unique_ptr<Command> AddCalibrateCommand(CLI::App& app);
std::unique_ptr<Command> AddAuthorCommand(CLI::App& app);
std::unique_ptr<Command> AddTeachCommand(CLI::App& app);
std::unique_ptr<Command> AddTrackCommand(CLI::App& app);
std::unique_ptr<Command> AddOutlineCommand(CLI::App& app);
std::unique_ptr<Command> AddScanCommand(CLI::App& app);
std::unique_ptr<Command> AddReportCommand(CLI::App& app);
std::unique_ptr<Command> AddRigCommand(CLI::App& app);

}  // namespace sar::app
