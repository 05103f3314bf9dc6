#include "sar/core/error.h"

namespace sar {

std::string SourceLocation::ToString() const {
  std::ostringstream os;
  os << file;
  if (!file.empty() && line > 0) {
    os << ':' << line;
    if (column > 0) os << ':' << column;
  }
  if (!key.empty()) os << (file.empty() ? "" : ": ") << "key '" << key << "'";
  return os.str();
}

InputError::InputError(SourceLocation where, const std::string& message)
    : std::runtime_error(where.ToString().empty() ? message : where.ToString() + ": " + message),
      where_(std::move(where)),
      message_(message) {}

namespace internal {
void ThrowCheck(const char* file, int line, const char* expr, const std::string& msg) {
  std::ostringstream os;
  os << file << ':' << line << ": check failed: " << expr;
  if (!msg.empty()) os << " (" << msg << ')';
  throw CheckError(os.str());
}
}  // namespace internal

}  // namespace sar
