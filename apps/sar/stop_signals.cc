#include "stop_signals.h"

#include <atomic>
#include <csignal>

namespace sar::app {
namespace {

std::atomic<int> g_signal{0};
extern "C" void OnStopSignal(int signal) { g_signal = signal; }

}  // namespace

StopSignals::StopSignals() {
  g_signal = 0;
  struct sigaction a {};
  a.sa_handler = OnStopSignal;
  a.sa_flags = SA_RESTART;
  sigemptyset(&a.sa_mask);
  sigaction(SIGINT, &a, &previous_int_);
  sigaction(SIGTERM, &a, &previous_term_);
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &previous_int_, nullptr);
  sigaction(SIGTERM, &previous_term_, nullptr);
}

std::string StopSignals::Reason() {
  const int s = g_signal;
  return s == SIGINT ? "interrupted (SIGINT)" : s == SIGTERM ? "terminated (SIGTERM)" : "";
}

}  // namespace sar::app
