#include "sar/assets/image.h"

#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <cstring>

#include "sar/core/error.h"
#include "sar/core/paths.h"

namespace sar {

Image DecodeImage(const uint8_t* data, size_t size, const std::string& name) {
  int w = 0, h = 0, channels = 0;
  stbi_uc* pixels = stbi_load_from_memory(data, static_cast<int>(size), &w, &h, &channels, 4);
  if (!pixels) {
    throw InputError({name, 0, 0, ""}, std::string("cannot decode image: ") + stbi_failure_reason());
  }
  Image img(w, h);
  std::memcpy(img.rgba.data(), pixels, img.rgba.size());
  stbi_image_free(pixels);
  return img;
}

Image LoadImage(const std::string& path) {
  const std::string bytes = ReadFile(path);
  return DecodeImage(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), path);
}

std::string EncodePng(const Image& image) {
  std::string out;
  auto append = [](void* ctx, void* data, int size) {
    static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), static_cast<size_t>(size));
  };
  if (!stbi_write_png_to_func(append, &out, image.width, image.height, 4, image.rgba.data(), image.width * 4)) {
    throw InputError({"", 0, 0, "png"},
                     "PNG encoding failed (" + std::to_string(image.width) + "x" + std::to_string(image.height) + ")");
  }
  return out;
}

void SavePng(const std::string& path, const Image& image) { WriteFileAtomically(path, EncodePng(image)); }

}  // namespace sar
