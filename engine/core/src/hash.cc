#include "sar/core/hash.h"

#include <cstdio>
#include <fstream>

#include "sar/core/error.h"

namespace sar {

Fnv1a& Fnv1a::Add(const void* data, size_t n) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) h_ = (h_ ^ b[i]) * 1099511628211ull;
  return *this;
}

Fnv1a& Fnv1a::AddFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0, ""}, "cannot read the file");
  char buffer[1 << 16];
  while (in) {
    in.read(buffer, sizeof buffer);
    Add(buffer, static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw InputError({path, 0, 0, ""}, "cannot read the file");
  return *this;
}

std::string Fnv1a::Hex() const {
  char s[17];
  std::snprintf(s, sizeof s, "%016llx", static_cast<unsigned long long>(h_));
  return s;
}

}  // namespace sar
