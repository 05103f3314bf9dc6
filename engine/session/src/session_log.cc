#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/session/session.h"

namespace sar::session {

std::string UtcTimestamp(std::chrono::system_clock::time_point when) {
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(when.time_since_epoch()).count();
  const std::time_t secs = static_cast<std::time_t>(ms / 1000 - (ms % 1000 < 0 ? 1 : 0));
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char s[64];
  std::snprintf(s,
                sizeof s,
                "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ",
                tm.tm_year + 1900,
                tm.tm_mon + 1,
                tm.tm_mday,
                tm.tm_hour,
                tm.tm_min,
                tm.tm_sec,
                static_cast<int>(((ms % 1000) + 1000) % 1000));
  return s;
}

SessionLog::SessionLog(const std::string& path) : path_(path) {
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  std::string text;
  if (std::filesystem::exists(path)) text = ReadFile(path);
  // Keep whole lines that parse; a torn last line is cut off.
  size_t good_end = 0, start = 0;
  while (start < text.size()) {
    const size_t nl = text.find('\n', start);
    if (nl == std::string::npos) break;  // no newline: torn
    const std::string line = text.substr(start, nl - start);
    try {
      const nlohmann::json j = nlohmann::json::parse(line);
      previous_.push_back({j.at("event").get<std::string>(), j.at("t").get<double>(), line});
    } catch (const std::exception&) {
      throw InputError({path, static_cast<int>(previous_.size()) + 1, 0, ""},
                       "the session log has a line that is not a log event; move the file away to start afresh");
    }
    good_end = nl + 1;
    start = nl + 1;
  }
  if (good_end < text.size()) {
    repaired_ = true;
    std::filesystem::resize_file(path, good_end, ec);
    if (ec) throw InputError({path, 0, 0, ""}, "cannot repair the torn last line: " + ec.message());
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw InputError({path, 0, 0, ""}, std::string("cannot open the session log: ") + std::strerror(errno));
}

SessionLog::~SessionLog() {
  if (fd_ >= 0) ::close(fd_);
}

void SessionLog::Append(const std::string& event, double t, const std::string& fields_json) {
  nlohmann::json j = nlohmann::json::parse(fields_json);
  SAR_CHECK(j.is_object());
  j["event"] = event;
  j["t"] = std::round(t * 1000.0) / 1000.0;
  j["utc"] = UtcTimestamp(std::chrono::system_clock::now());
  const std::string line = j.dump() + "\n";
  std::lock_guard lock(mutex_);
  // One write per line: with O_APPEND a reader (or a crash) sees whole lines or a torn last one.
  size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      throw InputError({path_, 0, 0, ""}, std::string("cannot write the session log: ") + std::strerror(errno));
    done += static_cast<size_t>(n);
  }
  ::fdatasync(fd_);
  appended_.push_back({event, t, line.substr(0, line.size() - 1)});
}

std::vector<LogEvent> SessionLog::CurrentSession() const {
  std::lock_guard lock(mutex_);
  std::vector<LogEvent> all = previous_;
  all.insert(all.end(), appended_.begin(), appended_.end());
  size_t start = 0;
  for (size_t i = 0; i < all.size(); ++i) {
    if (all[i].event == "session_start") {
      const nlohmann::json j = nlohmann::json::parse(all[i].json);
      if (!j.value("resumed", false)) start = i;
    }
  }
  return {all.begin() + static_cast<std::ptrdiff_t>(start), all.end()};
}

int ResumeStep(const lesson::Lesson& lesson, const std::vector<LogEvent>& events) {
  int step = -1;
  for (const LogEvent& e : events) {
    if (e.event == "session_end") step = -1;
    if (e.event == "step_entered") step = lesson.StepIndex(nlohmann::json::parse(e.json).value("step", ""));
  }
  return step;
}

std::string UnitSerial(const std::vector<LogEvent>& session) {
  for (const LogEvent& e : session)
    if (e.event == "session_start") return nlohmann::json::parse(e.json).value("serial", "");
  return "";
}

int CountUnits(const std::vector<LogEvent>& events) {
  int n = 0;
  for (const LogEvent& e : events)
    n += e.event == "session_start" && !nlohmann::json::parse(e.json).value("resumed", false);
  return n;
}

std::vector<StepTime> CycleTimes(const lesson::Lesson& lesson, const std::vector<LogEvent>& events) {
  std::vector<StepTime> times;
  for (const lesson::Step& s : lesson.steps) times.push_back({s.id, 0, 0});
  for (const LogEvent& e : events) {
    if (e.event != "step_left") continue;
    const nlohmann::json j = nlohmann::json::parse(e.json);
    const int i = lesson.StepIndex(j.value("step", ""));
    if (i < 0) continue;
    times[i].visits += 1;
    times[i].total_s += j.value("duration_s", 0.0);
  }
  return times;
}

}  // namespace sar::session
