#include "canvas.h"

#include <algorithm>
#include <cmath>

#include "sar/text/text.h"

namespace sar::lesson::detail {

void Put(Image& img, int x, int y, const Rgb& c) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
  uint8_t* d = img.at(x, y);
  for (int i = 0; i < 3; ++i) d[i] = static_cast<uint8_t>(c[i]);
  d[3] = 255;
}

void Line(Image& img, const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Rgb& c, double width, double dash_px) {
  // Every pixel whose centre lies within width / 2 of the segment: centred on it to a fraction of
  // a pixel whatever the width (the bench check's lines are where they say to the millimetre).
  const double r = std::max(width, 1.0) / 2;
  const Eigen::Vector2d d = b - a;
  const double len2 = d.squaredNorm(), len = std::sqrt(len2);
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)));
  const int x1 = std::min(img.width - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r)));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)));
  const int y1 = std::min(img.height - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r)));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector2d p(x, y);
      const double s = len2 > 0 ? std::clamp((p - a).dot(d) / len2, 0.0, 1.0) : 0.0;
      if ((a + s * d - p).squaredNorm() > r * r) continue;
      if (dash_px > 0 && std::fmod(s * len, 2 * dash_px) > dash_px) continue;
      Put(img, x, y, c);
    }
}

void Polygon(Image& img, const std::vector<Eigen::Vector2d>& px, const Rgb& c, double width, double dash_px) {
  for (size_t i = 0; i < px.size(); ++i) Line(img, px[i], px[(i + 1) % px.size()], c, width, dash_px);
}

void Disc(Image& img, const Eigen::Vector2d& centre, double radius_px, const Rgb& c) {
  const int x0 = static_cast<int>(std::floor(centre.x() - radius_px)),
            x1 = static_cast<int>(std::ceil(centre.x() + radius_px));
  const int y0 = static_cast<int>(std::floor(centre.y() - radius_px)),
            y1 = static_cast<int>(std::ceil(centre.y() + radius_px));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x)
      if ((Eigen::Vector2d(x, y) - centre).squaredNorm() <= radius_px * radius_px) Put(img, x, y, c);
}

void Label(Image& img, text::Font& font, const std::string& s, const Eigen::Vector2d& at, const Rgb& c) {
  const std::u32string u = text::DecodeUtf8(s);
  const Eigen::Vector4f color(c.x() / 255.0f, c.y() / 255.0f, c.z() / 255.0f, 1.0f);
  // A dark backing so labels read over content and grid alike.
  const int w = text::TextWidth(font, u), x = static_cast<int>(at.x()), y = static_cast<int>(at.y());
  for (int yy = y - font.ascender() - 1; yy <= y + font.descender() + 1; ++yy)
    for (int xx = x - 2; xx <= x + w + 2; ++xx)
      if (xx >= 0 && yy >= 0 && xx < img.width && yy < img.height) {
        uint8_t* d = img.at(xx, yy);
        for (int i = 0; i < 3; ++i) d[i] = static_cast<uint8_t>(d[i] / 4);
      }
  text::DrawText(img, font, u, x, y, color);
}

}  // namespace sar::lesson::detail
