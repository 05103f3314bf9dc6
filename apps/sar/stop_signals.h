#pragma once
// SIGINT (Ctrl-C) and SIGTERM while a session or a bench check runs: it ends cleanly at its next
// frame, with its log and files intact.

#include <signal.h>

#include <string>

namespace sar::app {

/// Installs the handlers for as long as it lives (one at a time). SA_RESTART: reads and writes
/// (a session's log, its video files) go on through a signal; `sar teach`'s serial prompt polls
/// stdin and Reason().
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  /// "interrupted (SIGINT)", "terminated (SIGTERM)", or "" while no signal came.
  static std::string Reason();

 private:
  struct sigaction previous_int_ {};
  struct sigaction previous_term_ {};
};

}  // namespace sar::app
