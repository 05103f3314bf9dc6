#pragma once
// One pattern for every options struct (docs/development.md, "Options"). A struct lists each of
// its fields once, in a table: the YAML key, the member and the range it may take, then the rules
// that tie fields together. From that one table come
//   IsValid(o, &why): the first field outside its range, named with its range
//     ("min_points must be at least 1 (got 0)"), else the first broken rule;
//   Check(o): IsValid as a precondition (CheckError);
//   Load(node): a YAML map read key by key. An unknown key (with the closest known one), a value
//     of the wrong type or outside its range, and a broken rule are InputErrors at that value's
//     file, line and key.
// Tables are built once: `static const OptionTable<T>& Table()` in the struct.

#include <cstdint>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "sar/core/error.h"
#include "sar/core/yaml.h"

namespace sar {

/// The values a number may take: [min, max], either end open or unbounded.
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false, max_open = false;

  static Range Any() { return {}; }
  static Range AtLeast(double v) { return {v, std::numeric_limits<double>::infinity(), false, false}; }
  static Range Above(double v) { return {v, std::numeric_limits<double>::infinity(), true, false}; }
  static Range Between(double a, double b) { return {a, b, false, false}; }
  static Range AboveUpTo(double a, double b) { return {a, b, true, false}; }
  static Range Inside(double a, double b) { return {a, b, true, true}; }

  bool Contains(double x) const {
    if (!(x == x)) return false;  // NaN
    return (min_open ? x > min : x >= min) && (max_open ? x < max : x <= max);
  }
  /// "at least 1", "above 0", "between 0 and 1", "above 0 and at most 1", "any number".
  std::string Describe() const {
    std::ostringstream os;
    const bool lo = min > -std::numeric_limits<double>::infinity();
    const bool hi = max < std::numeric_limits<double>::infinity();
    if (lo && hi && !min_open && !max_open) {
      os << "between " << min << " and " << max;
    } else {
      if (lo) os << (min_open ? "above " : "at least ") << min;
      if (lo && hi) os << " and ";
      if (hi) os << (max_open ? "below " : "at most ") << max;
      if (!lo && !hi) os << "any number";
    }
    return os.str();
  }
};

template <class T>
class OptionTable {
 public:
  using Reader = std::function<void(const YamlNode&, T*)>;
  using Validator = std::function<std::string(const T&)>;  ///< "" when valid, else what is wrong

  OptionTable& Add(const char* key, double T::*m, Range r = Range::Any()) { return Number(key, m, r); }
  OptionTable& Add(const char* key, int T::*m, Range r = Range::Any()) { return Number(key, m, r); }
  OptionTable& Add(const char* key, bool T::*m) {
    entries_.push_back({key, [m](const YamlNode& n, T* o) { o->*m = n.AsBool(); }, {}});
    return *this;
  }
  /// A nested options struct under `key`, read and checked with its own table.
  template <class U>
  OptionTable& Section(const char* key, U T::*m, const OptionTable<U>& table) {
    const std::string prefix = std::string(key) + ".";
    entries_.push_back({key,
                        [m, &table](const YamlNode& n, T* o) { o->*m = table.Load(n, o->*m); },
                        [m, &table, prefix](const T& o) {
                          std::string why;
                          return table.IsValid(o.*m, &why) ? std::string() : prefix + why;
                        }});
    return *this;
  }
  /// A field with a reader of its own (a vector, a box); `validate` may be empty.
  OptionTable& Custom(const char* key, Reader read, Validator validate = {}) {
    entries_.push_back({key, std::move(read), std::move(validate)});
    return *this;
  }
  /// A rule over several fields (checked after every field is in range).
  OptionTable& Rule(Validator rule) {
    rules_.push_back(std::move(rule));
    return *this;
  }
  /// Runs after a Load has read the keys (defaults that depend on other fields).
  OptionTable& AfterLoad(Reader fixup) {
    after_load_.push_back(std::move(fixup));
    return *this;
  }

  std::vector<std::string> Keys() const {
    std::vector<std::string> keys;
    for (const Entry& e : entries_) keys.push_back(e.key);
    return keys;
  }

  bool IsValid(const T& o, std::string* why) const {
    for (const Entry& e : entries_) {
      if (!e.validate) continue;
      const std::string problem = e.validate(o);
      if (!problem.empty()) return Fail(why, problem);
    }
    for (const Validator& rule : rules_) {
      const std::string problem = rule(o);
      if (!problem.empty()) return Fail(why, problem);
    }
    return true;
  }

  void Check(const T& o) const {
    std::string why;
    SAR_CHECK_MSG(IsValid(o, &why), why);
  }

  /// Reads the keys present in the map over `o` (the defaults); see the header comment.
  T Load(const YamlNode& node, T o = T()) const {
    node.CheckKeys(Keys());
    for (const Entry& e : entries_) {
      if (auto v = node.Find(e.key)) {
        e.read(*v, &o);
        if (e.validate) {
          const std::string problem = e.validate(o);
          if (!problem.empty()) v->Fail(problem);
        }
      }
    }
    for (const Reader& fixup : after_load_) fixup(node, &o);
    for (const Validator& rule : rules_) {
      const std::string problem = rule(o);
      if (!problem.empty()) node.Fail(problem);
    }
    return o;
  }

 private:
  struct Entry {
    std::string key;
    Reader read;
    Validator validate;
  };

  template <class V>
  OptionTable& Number(const char* key, V T::*m, Range r) {
    const std::string k = key;
    entries_.push_back({k,
                        [m](const YamlNode& n, T* o) {
                          if constexpr (std::is_same_v<V, int>) {
                            o->*m = n.AsInt();
                          } else {
                            o->*m = n.AsDouble();
                          }
                        },
                        [m, r, k](const T& o) {
                          const double v = static_cast<double>(o.*m);
                          if (r.Contains(v)) return std::string();
                          std::ostringstream os;
                          os << k << " must be " << r.Describe() << " (got " << v << ")";
                          return os.str();
                        }});
    return *this;
  }

  static bool Fail(std::string* why, const std::string& problem) {
    if (why) *why = problem;
    return false;
  }

  std::vector<Entry> entries_;
  std::vector<Validator> rules_;
  std::vector<Reader> after_load_;
};

}  // namespace sar
