// sar report: cycle-time statistics from session logs (docs/teaching.md, "Reports").
#include <filesystem>
#include <fstream>
#include <iostream>

#include "commands.h"
#include "sar/core/error.h"
#include "sar/session/report.h"

namespace sar::app {
namespace {

void Write(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  if (!f) throw InputError({path, 0, 0, ""}, "cannot write the report");
}

class ReportCommand final : public Command {
 public:
  explicit ReportCommand(CLI::App& app) {
    cli = app.add_subcommand("report", "Cycle times per step and per unit from session logs: CSV and an HTML page");
    cli->footer(
        "Writes OUT/units.csv (a row per unit), OUT/steps.csv (a row per unit and step) and OUT/report.html (per-step\n"
        "box plots and the trend over units). Example: sar report out/teach/session.jsonl -o out/report");
    cli->add_option("logs", logs_, "Session logs (session.jsonl), in order")->required()->check(CLI::ExistingFile);
    cli->add_option("-o,--out", out_, "Folder for the report")->capture_default_str();
  }

  int Run() override {
    const session::CycleReport r = session::ReadCycleReport(logs_);
    std::error_code ec;
    std::filesystem::create_directories(out_, ec);
    if (ec) throw InputError({out_, 0, 0, "--out"}, "cannot create the folder: " + ec.message());
    Write(out_ + "/units.csv", session::UnitsCsv(r));
    Write(out_ + "/steps.csv", session::StepsCsv(r));
    Write(out_ + "/report.html", session::ReportHtml(r));
    for (const std::string& w : r.warnings) std::cerr << "sar report: " << w << "\n";
    int complete = 0;
    for (const session::UnitRecord& u : r.units) complete += u.status == "complete";
    std::cout << "sar report: " << r.units.size() << " units (" << complete << " complete), " << r.step_ids.size()
              << " steps; wrote " << out_ << "/units.csv, steps.csv and report.html\n";
    return r.units.empty() ? kExitIncomplete : kExitOk;
  }

  std::vector<std::string> logs_;
  std::string out_ = "out/report";
};

}  // namespace

std::unique_ptr<Command> AddReportCommand(CLI::App& app) { return std::make_unique<ReportCommand>(app); }

}  // namespace sar::app
