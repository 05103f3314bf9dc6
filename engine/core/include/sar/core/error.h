#pragma once
// Two error channels (docs/architecture.md, "Errors"):
//  - SAR_CHECK*: a broken precondition is a bug; it throws sar::CheckError naming the source file
//    and line of the check. Never caught except at the top of a program to print it.
//  - sar::InputError: bad user input (a file people edit, a calibration file, a missing asset or
//    device). It names the file, the line and column where known, and the key. Sessions catch it
//    and keep running; programs print it and exit with status 1.

#include <sstream>
#include <stdexcept>
#include <string>

namespace sar {

/// A location in a file a person edits. line and column are 1-based; 0 means unknown.
struct SourceLocation {
  std::string file;
  int line = 0;
  int column = 0;
  std::string key;  ///< dotted key path, e.g. "objects[2].mesh"; empty when not about one key

  /// "file:line:column: key 'k'" with the unknown parts left out.
  std::string ToString() const;
};

/// Bad user input: what is wrong, where, and (in the message) what to do.
class InputError : public std::runtime_error {
 public:
  InputError(SourceLocation where, const std::string& message);
  const SourceLocation& where() const { return where_; }
  const std::string& message() const { return message_; }

 private:
  SourceLocation where_;
  std::string message_;
};

/// A broken precondition (a bug in the caller).
class CheckError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace internal {
[[noreturn]] void ThrowCheck(const char* file, int line, const char* expr, const std::string& msg);
}  // namespace internal

}  // namespace sar

#define SAR_CHECK(cond)                                                      \
  do {                                                                       \
    if (!(cond)) ::sar::internal::ThrowCheck(__FILE__, __LINE__, #cond, ""); \
  } while (false)

/// SAR_CHECK_MSG(x > 0, "x = " << x)
#define SAR_CHECK_MSG(cond, stream_expr)                                           \
  do {                                                                             \
    if (!(cond)) {                                                                 \
      std::ostringstream sar_check_os_;                                            \
      sar_check_os_ << stream_expr;                                                \
      ::sar::internal::ThrowCheck(__FILE__, __LINE__, #cond, sar_check_os_.str()); \
    }                                                                              \
  } while (false)
