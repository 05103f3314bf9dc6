#pragma once
// File helpers shared by every module that reads or writes files.

#include <cstdint>
#include <string>
#include <string_view>

namespace sar {

/// `relative` resolved against the folder holding `file` (absolute paths are returned as is).
std::string ResolveBeside(const std::string& file, const std::string& relative);

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename, so a
/// reader never sees half a file. Creates missing parent folders. Throws InputError on failure.
void WriteFileAtomically(const std::string& path, std::string_view bytes);

/// Creates the folder `path` and its parents if missing. An InputError naming the path and
/// `key` (the option or setting that gave it) when it is a file or cannot be created.
void MakeFolder(const std::string& path, const std::string& key);

/// Reads a whole file; an InputError naming the file if it cannot be read.
std::string ReadFile(const std::string& path);

/// `value` in decimal with leading zeros to at least `digits` digits (file names: pose_03).
std::string ZeroPadded(uint64_t value, int digits);

/// Where results worth keeping between runs go: $SAR_CACHE_DIR, else $XDG_CACHE_HOME/sar, else
/// ~/.cache/sar.
std::string DefaultCacheDir();

}  // namespace sar
