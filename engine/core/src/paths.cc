#include "sar/core/paths.h"

#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "sar/core/error.h"

namespace sar {
namespace fs = std::filesystem;

std::string ResolveBeside(const std::string& file, const std::string& relative) {
  const fs::path rel(relative);
  if (rel.is_absolute()) return relative;
  return (fs::path(file).parent_path() / rel).lexically_normal().string();
}

void WriteFileAtomically(const std::string& path, std::string_view bytes) {
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError({path, 0, 0, ""}, std::string("cannot write: ") + std::strerror(errno));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      fs::remove(tmp, ec);
      throw InputError({path, 0, 0, ""}, "write failed (disk full?)");
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError({path, 0, 0, ""}, "cannot replace file: " + ec.message());
  }
}

void MakeFolder(const std::string& path, const std::string& key) {
  std::error_code ec;
  if (fs::exists(path, ec) && !fs::is_directory(path, ec))
    throw InputError({path, 0, 0, key}, "is a file, not a folder; name a folder");
  fs::create_directories(path, ec);
  if (ec) throw InputError({path, 0, 0, key}, "cannot create the folder: " + ec.message());
}

std::string ZeroPadded(uint64_t value, int digits) {
  std::string s = std::to_string(value);
  if (static_cast<int>(s.size()) < digits) s.insert(0, static_cast<size_t>(digits) - s.size(), '0');
  return s;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0, ""}, "cannot open file (does it exist, is it readable?)");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string DefaultCacheDir() {
  if (const char* d = std::getenv("SAR_CACHE_DIR"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/sar";
  if (const char* home = std::getenv("HOME"); home && *home) return std::string(home) + "/.cache/sar";
  return "out/cache";
}

}  // namespace sar
