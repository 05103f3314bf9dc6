#pragma once
// A content fingerprint: 64-bit FNV-1a over bytes (cache keys, the lesson content a session ran).
// Not a cryptographic hash: it tells revisions apart, it does not protect against forgery.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace sar {

class Fnv1a {
 public:
  Fnv1a& Add(const void* data, size_t n);
  Fnv1a& Add(std::string_view text) { return Add(text.data(), text.size()); }
  /// The file's bytes; an InputError naming it when it cannot be read.
  Fnv1a& AddFile(const std::string& path);
  uint64_t value() const { return h_; }
  std::string Hex() const;  ///< 16 lower-case hex digits

 private:
  uint64_t h_ = 14695981039346656037ull;  // the 64-bit offset basis
};

}  // namespace sar
