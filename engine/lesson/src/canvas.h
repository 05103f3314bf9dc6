#pragma once
// Drawing on a picture of the bench, in pixels: lines, outlines and labels. The top view
// (top_view.cc) and the bench check (bench_check.cc) draw with these. Private to the lesson module.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "sar/assets/image.h"

namespace sar::text {
class Font;
}  // namespace sar::text

namespace sar::lesson::detail {

using Rgb = Eigen::Vector3i;  ///< 0..255

/// One pixel, opaque; nothing outside the image.
void Put(Image& img, int x, int y, const Rgb& c);
/// A line `width` pixels wide (at least 1), centred on the segment; `dash_px` > 0 draws it
/// dashed. Pixel (x, y) is the square around the point (x, y).
void Line(
    Image& img, const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Rgb& c, double width, double dash_px = 0);
/// A closed outline through `px`.
void Polygon(Image& img, const std::vector<Eigen::Vector2d>& px, const Rgb& c, double width, double dash_px = 0);
/// A filled disc.
void Disc(Image& img, const Eigen::Vector2d& centre, double radius_px, const Rgb& c);
/// A line of text with its baseline's start at `at`, on a darkened backing so that it reads
/// over anything drawn below it.
void Label(Image& img, text::Font& font, const std::string& s, const Eigen::Vector2d& at, const Rgb& c);

}  // namespace sar::lesson::detail
