#include "sar/session/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "sar/core/error.h"
#include "sar/core/paths.h"
#include "sar/core/stats.h"

namespace sar::session {

double UnitRecord::cycle_s() const { return std::accumulate(step_s.begin(), step_s.end(), 0.0); }

namespace {

std::vector<nlohmann::json> ReadEvents(const std::string& path, std::vector<std::string>* warnings) {
  const std::string text = ReadFile(path);
  std::vector<nlohmann::json> events;
  size_t start = 0;
  int line = 0;
  while (start < text.size()) {
    ++line;
    const size_t nl = text.find('\n', start);
    const bool last = nl == std::string::npos;
    const std::string s = text.substr(start, last ? std::string::npos : nl - start);
    start = last ? text.size() : nl + 1;
    if (s.empty()) continue;
    try {
      nlohmann::json j = nlohmann::json::parse(s);
      if (!j.is_object() || !j.contains("event")) throw std::runtime_error("no event");
      events.push_back(std::move(j));
    } catch (const std::exception&) {
      if (last) {
        warnings->push_back(path + ":" + std::to_string(line) +
                            ": a torn last line (the program was killed while writing it) is left out");
        break;
      }
      throw InputError({path, line, 0, ""}, "the session log has a line that is not a log event");
    }
  }
  return events;
}

std::string Str(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

std::string Csv(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (const char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string Num(double v, int decimals = 2) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

std::string Html(const std::string& s) {
  std::string o;
  for (const char c : s) {
    switch (c) {
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '&':
        o += "&amp;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

// Quartile by linear interpolation between order statistics (the box plot's usual rule).
double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(at));
  const size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (at - static_cast<double>(i)) * (v[j] - v[i]);
}

// A "nice" axis top: 1, 2 or 5 times a power of ten at or above v.
double NiceTop(double v) {
  if (v <= 0) return 1;
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  for (const double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= v) return m * p;
  return 10 * p;
}

constexpr int kW = 760, kH = 300, kLeft = 56, kRight = 16, kTop = 16, kBottom = 56;

std::string Axes(double top, const std::string& y_label) {
  std::ostringstream o;
  const int plot_h = kH - kTop - kBottom;
  for (int k = 0; k <= 5; ++k) {
    const double v = top * k / 5;
    const int y = kTop + plot_h - static_cast<int>(std::lround(plot_h * k / 5.0));
    o << "<line x1='" << kLeft << "' y1='" << y << "' x2='" << kW - kRight << "' y2='" << y
      << "' stroke='#ddd'/><text x='" << kLeft - 6 << "' y='" << y + 4 << "' text-anchor='end'>"
      << Num(v, top < 5 ? 1 : 0) << "</text>";
  }
  o << "<text x='14' y='" << kTop + plot_h / 2 << "' transform='rotate(-90 14 " << kTop + plot_h / 2
    << ")' text-anchor='middle'>" << Html(y_label) << "</text>";
  return o.str();
}

std::string BoxPlots(const CycleReport& r, const std::vector<const UnitRecord*>& done) {
  const size_t n = r.step_ids.size();
  double top = 0;
  for (const UnitRecord* u : done)
    for (double s : u->step_s) top = std::max(top, s);
  top = NiceTop(top * 1.05);
  const int plot_h = kH - kTop - kBottom;
  const double slot = static_cast<double>(kW - kLeft - kRight) / static_cast<double>(std::max<size_t>(n, 1));
  auto y = [&](double v) { return kTop + plot_h - plot_h * v / top; };
  std::ostringstream o;
  o << "<svg class='plot' xmlns='http://www.w3.org/2000/svg' width='" << kW << "' height='" << kH
    << "' font-family='sans-serif' font-size='11'>" << Axes(top, "seconds");
  for (size_t i = 0; i < n; ++i) {
    std::vector<double> v;
    for (const UnitRecord* u : done)
      if (i < u->step_s.size()) v.push_back(u->step_s[i]);
    const double cx = kLeft + slot * (static_cast<double>(i) + 0.5), bw = std::min(40.0, slot * 0.5);
    o << "<text x='" << cx << "' y='" << kH - kBottom + 16 << "' text-anchor='middle'>" << Html(r.step_ids[i])
      << "</text>";
    if (v.empty()) continue;
    const double lo = *std::min_element(v.begin(), v.end()), hi = *std::max_element(v.begin(), v.end());
    const double q1 = Quantile(v, 0.25), q2 = Quantile(v, 0.5), q3 = Quantile(v, 0.75);
    o << "<line x1='" << cx << "' y1='" << y(lo) << "' x2='" << cx << "' y2='" << y(hi) << "' stroke='#333'/>";
    for (double w : {lo, hi})
      o << "<line x1='" << cx - bw / 4 << "' y1='" << y(w) << "' x2='" << cx + bw / 4 << "' y2='" << y(w)
        << "' stroke='#333'/>";
    o << "<rect x='" << cx - bw / 2 << "' y='" << y(q3) << "' width='" << bw << "' height='"
      << std::max(1.0, y(q1) - y(q3)) << "' fill='#8fb8de' stroke='#333'/>";
    o << "<line x1='" << cx - bw / 2 << "' y1='" << y(q2) << "' x2='" << cx + bw / 2 << "' y2='" << y(q2)
      << "' stroke='#c0392b' stroke-width='2'/>";
  }
  o << "</svg>";
  return o.str();
}

std::string Trend(const std::vector<const UnitRecord*>& done) {
  double top = 0;
  for (const UnitRecord* u : done) top = std::max(top, u->cycle_s());
  top = NiceTop(top * 1.05);
  const int plot_h = kH - kTop - kBottom, plot_w = kW - kLeft - kRight;
  const size_t n = done.size();
  auto x = [&](size_t i) { return kLeft + (n > 1 ? plot_w * static_cast<double>(i) / (n - 1) : plot_w / 2.0); };
  auto y = [&](double v) { return kTop + plot_h - plot_h * v / top; };
  std::ostringstream o;
  o << "<svg class='plot' xmlns='http://www.w3.org/2000/svg' width='" << kW << "' height='" << kH
    << "' font-family='sans-serif' font-size='11'>" << Axes(top, "cycle time, s");
  std::vector<double> cycles;
  for (const UnitRecord* u : done) cycles.push_back(u->cycle_s());
  if (!cycles.empty()) {
    const double median = Quantile(cycles, 0.5);
    o << "<line x1='" << kLeft << "' y1='" << y(median) << "' x2='" << kW - kRight << "' y2='" << y(median)
      << "' stroke='#c0392b' stroke-dasharray='4 3'/>";
  }
  o << "<polyline fill='none' stroke='#2c6fad' stroke-width='1.5' points='";
  for (size_t i = 0; i < n; ++i) o << x(i) << "," << y(cycles[i]) << " ";
  o << "'/>";
  for (size_t i = 0; i < n; ++i) {
    o << "<circle cx='" << x(i) << "' cy='" << y(cycles[i]) << "' r='3' fill='#2c6fad'><title>" << Html(done[i]->serial)
      << ": " << Num(cycles[i], 1) << " s</title></circle>";
    if (n <= 20 || i % ((n + 19) / 20) == 0)
      o << "<text x='" << x(i) << "' y='" << kH - kBottom + 16 << "' text-anchor='middle'>" << i + 1 << "</text>";
  }
  o << "<text x='" << kLeft + plot_w / 2 << "' y='" << kH - 12
    << "' text-anchor='middle'>unit (complete units, in order)</text>";
  o << "</svg>";
  return o.str();
}

}  // namespace

CycleReport ReadCycleReport(const std::vector<std::string>& logs) {
  CycleReport r;
  for (const std::string& path : logs) {
    std::map<std::string, int> index_of;
    UnitRecord* unit = nullptr;
    for (const nlohmann::json& e : ReadEvents(path, &r.warnings)) {
      const std::string kind = Str(e, "event"), utc = Str(e, "utc");
      if (kind == "session_start") {
        const bool resumed = e.value("resumed", false);
        if (!resumed || !unit) {
          if (resumed) r.warnings.push_back(path + ": a resumed session with no start before it counts as a unit");
          r.units.push_back({});
          unit = &r.units.back();
          unit->log = path;
          unit->serial = Str(e, "serial");
          unit->operator_name = Str(e, "operator");
          unit->lesson = Str(e, "lesson");
          unit->title = Str(e, "title");
          unit->revision = Str(e, "lesson_revision");
          unit->content_hash = Str(e, "content_hash");
          unit->start_utc = utc;
        }
        ++unit->runs;
        unit->status = "open";
      }
      if (!unit) continue;
      if (!utc.empty()) unit->end_utc = utc;
      if (kind == "step_entered" && e.contains("index") && e["index"].is_number_integer()) {
        const int i = e["index"].get<int>();
        const std::string id = Str(e, "step");
        if (i < 0 || i > 10000) continue;
        if (r.step_ids.size() <= static_cast<size_t>(i)) r.step_ids.resize(static_cast<size_t>(i) + 1);
        if (r.step_ids[static_cast<size_t>(i)].empty()) r.step_ids[static_cast<size_t>(i)] = id;
        index_of[id] = i;
      } else if (kind == "step_left") {
        const auto it = index_of.find(Str(e, "step"));
        if (it == index_of.end()) continue;
        const size_t i = static_cast<size_t>(it->second);
        if (unit->step_s.size() <= i) unit->step_s.resize(i + 1, 0.0), unit->visits.resize(i + 1, 0);
        unit->step_s[i] += e.value("duration_s", 0.0);
        unit->visits[i] += 1;
      } else if (kind == "session_end") {
        unit->status = "complete";
      } else if (kind == "session_stopped") {
        unit->status = e.value("aborted", false) ? "aborted" : "stopped";
      }
    }
  }
  for (UnitRecord& u : r.units) u.step_s.resize(r.step_ids.size(), 0.0), u.visits.resize(r.step_ids.size(), 0);
  std::map<std::string, int> lessons;
  for (const UnitRecord& u : r.units) ++lessons[u.title + " (revision " + u.revision + ")"];
  if (lessons.size() > 1) {
    std::string all;
    for (const auto& [name, n] : lessons) all += (all.empty() ? "" : "; ") + name + ": " + std::to_string(n);
    r.warnings.push_back("the logs hold units of more than one lesson or revision: " + all);
  }
  return r;
}

std::string UnitsCsv(const CycleReport& r) {
  std::ostringstream o;
  o << "unit,serial,operator,start_utc,end_utc,status,runs,cycle_s";
  for (const std::string& id : r.step_ids) o << "," << Csv(id + "_s");
  o << "\n";
  for (size_t k = 0; k < r.units.size(); ++k) {
    const UnitRecord& u = r.units[k];
    o << k + 1 << "," << Csv(u.serial) << "," << Csv(u.operator_name) << "," << u.start_utc << "," << u.end_utc << ","
      << u.status << "," << u.runs << "," << Num(u.cycle_s(), 3);
    for (double s : u.step_s) o << "," << Num(s, 3);
    o << "\n";
  }
  return o.str();
}

std::string StepsCsv(const CycleReport& r) {
  std::ostringstream o;
  o << "unit,serial,step,index,visits,seconds\n";
  for (size_t k = 0; k < r.units.size(); ++k) {
    const UnitRecord& u = r.units[k];
    for (size_t i = 0; i < r.step_ids.size(); ++i)
      o << k + 1 << "," << Csv(u.serial) << "," << Csv(r.step_ids[i]) << "," << i << "," << u.visits[i] << ","
        << Num(u.step_s[i], 3) << "\n";
  }
  return o.str();
}

std::string ReportHtml(const CycleReport& r) {
  std::vector<const UnitRecord*> done;
  std::map<std::string, int> by_status;
  for (const UnitRecord& u : r.units) {
    ++by_status[u.status];
    if (u.status == "complete") done.push_back(&u);
  }
  const std::string title = r.units.empty() ? "no units" : r.units.front().title;
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>Cycle times: " << Html(title)
    << "</title><style>body{font-family:sans-serif;margin:24px;color:#222}table{border-collapse:collapse;"
       "margin:8px 0 20px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f2f2f2}"
       "td.l,th.l{text-align:left}.warn{color:#a04000}</style></head><body>\n";
  o << "<h1>Cycle times: " << Html(title) << "</h1>\n<p>" << r.units.size() << " units";
  for (const auto& [status, n] : by_status) o << ", " << n << " " << Html(status);
  if (!r.units.empty())
    o << "; from " << Html(r.units.front().start_utc) << " to " << Html(r.units.back().end_utc) << " (UTC)";
  o << ". Revision " << Html(r.units.empty() ? "" : r.units.front().revision) << ", content "
    << Html(r.units.empty() ? "" : r.units.front().content_hash)
    << ". Figures over the complete units; a step's time is the session time spent in it.</p>\n";
  for (const std::string& w : r.warnings) o << "<p class='warn'>" << Html(w) << "</p>\n";
  o << "<h2>Per step</h2>\n<table><tr><th class='l'>step</th><th>units</th><th>median s</th><th>p90 s</th><th>mean "
       "s</th><th>min s</th><th>max s</th></tr>\n";
  for (size_t i = 0; i < r.step_ids.size(); ++i) {
    std::vector<double> v;
    for (const UnitRecord* u : done) v.push_back(u->step_s[i]);
    if (v.empty()) continue;
    o << "<tr><td class='l'>" << Html(r.step_ids[i]) << "</td><td>" << v.size() << "</td><td>" << Num(Quantile(v, 0.5))
      << "</td><td>" << Num(Quantile(v, 0.9)) << "</td><td>" << Num(Mean(v)) << "</td><td>"
      << Num(*std::min_element(v.begin(), v.end())) << "</td><td>" << Num(*std::max_element(v.begin(), v.end()))
      << "</td></tr>\n";
  }
  o << "</table>\n" << BoxPlots(r, done) << "\n<h2>Over units</h2>\n" << Trend(done);
  o << "\n<h2>Units</h2>\n<table><tr><th>#</th><th class='l'>serial</th><th class='l'>operator</th><th "
       "class='l'>start (UTC)</th><th class='l'>status</th><th>runs</th><th>cycle s</th></tr>\n";
  for (size_t k = 0; k < r.units.size(); ++k) {
    const UnitRecord& u = r.units[k];
    o << "<tr><td>" << k + 1 << "</td><td class='l'>" << Html(u.serial) << "</td><td class='l'>"
      << Html(u.operator_name) << "</td><td class='l'>" << Html(u.start_utc) << "</td><td class='l'>" << Html(u.status)
      << "</td><td>" << u.runs << "</td><td>" << Num(u.cycle_s(), 1) << "</td></tr>\n";
  }
  o << "</table>\n</body></html>\n";
  return o.str();
}

}  // namespace sar::session
