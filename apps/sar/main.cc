// sar: the spatial augmented reality projector runtime's command-line program.
#include <exception>
#include <iostream>
#include <memory>
#include <new>
#include <vector>

#include "commands.h"
#include "sar/core/error.h"

int main(int argc, char** argv) {
  CLI::App app{
      "sar: spatial augmented reality for assembly teaching. A projector, a camera and a depth sensor over a\n"
      "workbench: calibrate them, render projector images that land on the real parts, teach lessons.\n"
      "Every command runs headless; see docs/ and `sar <command> --help`."};
  app.set_version_flag("--version", std::string("sar ") + SAR_VERSION);
  app.require_subcommand(1);
  std::vector<std::unique_ptr<sar::app::Command>> commands;
  commands.push_back(sar::app::AddRenderCommand(app));
  commands.push_back(sar::app::AddSimCommand(app));
  commands.push_back(sar::app::AddCalibrateCommand(app));
  commands.push_back(sar::app::AddAuthorCommand(app));
  commands.push_back(sar::app::AddTeachCommand(app));
  commands.push_back(sar::app::AddTrackCommand(app));
  commands.push_back(sar::app::AddOutlineCommand(app));
  commands.push_back(sar::app::AddScanCommand(app));
  commands.push_back(sar::app::AddReportCommand(app));
  commands.push_back(sar::app::AddRigCommand(app));
  CLI11_PARSE(app, argc, argv);
  try {
    for (auto& c : commands) {
      if (c->cli->parsed()) return c->Run();
    }
  } catch (const sar::InputError& e) {
    std::cerr << "sar: error: " << e.what() << "\n";
    return sar::app::kExitInputError;
  } catch (const sar::CheckError& e) {
    std::cerr << "sar: internal error (a bug; please report it with this message): " << e.what() << "\n";
    return sar::app::kExitBug;
  } catch (const std::bad_alloc&) {
    std::cerr << "sar: error: out of memory. An input asks for more memory than this machine has: check the sizes "
                 "in the files you passed (image sizes, counts), or free memory and try again.\n";
    return sar::app::kExitOutOfMemory;
  } catch (const std::exception& e) {
    std::cerr << "sar: unexpected error (please report it with this message and the command line): " << e.what()
              << "\n";
    return sar::app::kExitUnexpected;
  } catch (...) {
    std::cerr << "sar: unexpected error of an unknown type (please report it with the command line)\n";
    return sar::app::kExitUnexpected;
  }
  return 0;
}
