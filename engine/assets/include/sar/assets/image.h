#pragma once
// 8-bit RGBA images on the CPU, top row first (OpenCV's and PNG's order).

#include <cstdint>
#include <string>
#include <vector>

namespace sar {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgba;  ///< width * height * 4 bytes, row-major, top row first

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgba(static_cast<size_t>(w) * h * 4, 0) {}
  bool empty() const { return width == 0 || height == 0; }
  uint8_t* at(int x, int y) { return &rgba[(static_cast<size_t>(y) * width + x) * 4]; }
  const uint8_t* at(int x, int y) const { return &rgba[(static_cast<size_t>(y) * width + x) * 4]; }
};

/// PNG, JPEG, TGA, BMP (stb_image); converted to RGBA. InputError naming the file on failure.
Image LoadImage(const std::string& path);
/// Decodes an image held in memory; `name` stands for the file in messages.
Image DecodeImage(const uint8_t* data, size_t size, const std::string& name);
/// PNG bytes of the image.
std::string EncodePng(const Image& image);
/// Writes a PNG atomically (creating parent folders).
void SavePng(const std::string& path, const Image& image);

}  // namespace sar
