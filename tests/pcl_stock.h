#pragma once
// PCL's stock pipeline, the peer of tests/tracking_bench (docs/tracking.md): built into the
// benchmark only, never into the shipped tracking library.

#include "sar/registration/align.h"

namespace sar::bench {

/// The PCL alignment tutorial: SampleConsensusPrerejective on FPFH of every point, then
/// pcl::IterativeClosestPoint. Needs scene normals. Scored with our measure, so the comparison
/// is fair.
registration::AlignReport AlignPclStock(const registration::Model& model,
                                        const registration::Cloud& scene,
                                        const registration::AlignOptions& accept);
/// pcl::IterativeClosestPoint from an initial pose (the stock tracking update).
registration::AlignReport RefinePclIcp(const registration::Model& model,
                                       const registration::Cloud& scene,
                                       const Pose& initial,
                                       const registration::IcpOptions& icp,
                                       const registration::AlignOptions& accept);

}  // namespace sar::bench
