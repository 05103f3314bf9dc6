#pragma once
// Cycle-time reports from session logs (`sar report`, docs/teaching.md "Reports"): the units a
// line built, how long each step took, and how that changed from unit to unit.
//
// A unit is what one fresh session_start begins: the runs that resume it (after a crash, a
// Ctrl-C) add to it, and its session_end completes it. Its step times are the session time spent
// in each step (step_left's duration_s, summed over visits and runs), so the time the program
// was not running does not count; its wall span is the UTC time from its first event to its last.

#include <string>
#include <vector>

namespace sar::session {

struct UnitRecord {
  std::string log;  ///< the file it was read from
  std::string serial, operator_name, lesson, title, revision, content_hash;
  std::string start_utc, end_utc;  ///< its first and last events' "utc" ("" in logs from before #14)
  /// complete (session_end), aborted (the quit key, a signal), stopped (a failure) or open (the
  /// log ends in the middle of it).
  std::string status = "open";
  int runs = 0;                ///< the session_starts it took (1 + resumes)
  std::vector<double> step_s;  ///< per step of the lesson, by its index; 0 when not reached
  std::vector<int> visits;     ///< per step
  double cycle_s() const;      ///< the sum of step_s
};

struct CycleReport {
  std::vector<std::string> step_ids;  ///< by index, as the logs' step_entered events name them
  std::vector<UnitRecord> units;      ///< in the order of the logs and of their events
  std::vector<std::string> warnings;  ///< a torn last line, units of another lesson, ...
};

/// Reads session logs (JSON lines; a torn last line is left out with a warning, a garbled one
/// elsewhere is an InputError naming its file and line). The files are only read.
CycleReport ReadCycleReport(const std::vector<std::string>& logs);

/// One row per unit: unit, serial, operator, start_utc, end_utc, status, runs, cycle_s, then a
/// column per step (seconds).
std::string UnitsCsv(const CycleReport& report);
/// One row per unit and step: serial, unit, step, index, visits, seconds.
std::string StepsCsv(const CycleReport& report);
/// A self-contained HTML page: the units, a box plot per step and a trend over units (inline
/// SVG, no scripts), figures over the complete units.
std::string ReportHtml(const CycleReport& report);

}  // namespace sar::session
