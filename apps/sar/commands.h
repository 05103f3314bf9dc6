#pragma once
// Sub-commands of `sar`. Each adds itself to the app and runs when parsed; Run() returns the
// exit status and lets sar::InputError escape (main prints it and exits 1).

#include <CLI/CLI.hpp>

namespace sar::app {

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

}  // namespace sar::app
