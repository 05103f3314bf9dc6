#pragma once
// A depth sensor's fixed, spatially varying error, as calibration measures it: an offset of the
// reading's inverse depth (1/z, the quantity a structured-light sensor measures as disparity) that
// depends on where in the image it is read (Herrera, Kannala and Heikkila 2012, "Joint depth and
// color camera calibration with distortion correction", the disparity distortion D(u, v); Smisek,
// Jancosek and Pajdla 2011 correct the same residual pattern). Stored on a coarse grid of nodes over
// the image and read bilinearly, so it holds the low spatial frequencies only.
//
// Corrected depth: 1/z = 1/z_read - offset(u, v).

#include <cstdint>
#include <string>
#include <vector>

namespace sar {

struct DepthCorrection {
  int width = 0, height = 0;  ///< the sensor image it was measured on, pixels
  int cols = 0, rows = 0;     ///< grid nodes across and down (nodes at the image's corners and evenly between)
  /// rows x cols, row-major: the reading's 1/z minus the true 1/z at each node, 1/m.
  std::vector<double> inverse_depth_offset_per_m;

  /// "" when usable, or what is wrong (sizes, non-finite or implausible offsets).
  std::string Problem() const;
  /// The offset at pixel (u, v) of an image `width` x `height` (the grid stretches to it), 1/m.
  double Offset(double u, double v) const;
  /// The four grid nodes around pixel (u, v) (row-major indices) and their bilinear weights:
  /// Offset is the weighted sum of their offsets (what a fit of the grid needs too).
  void Bilinear(double u, double v, int node[4], double weight[4]) const;
  /// Corrects a frame of depth in millimetres in place (0 = no reading stays 0).
  void Apply(std::vector<uint16_t>* depth_mm, int frame_width, int frame_height) const;
};

}  // namespace sar
