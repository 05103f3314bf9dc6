#pragma once
// PCL's stock pipeline, the peer of tests/tracking_bench (docs/tracking.md): built into the
// benchmark only, never into the shipped tracking library.

#include "sar/tracking/tracking.h"

namespace sar::bench {

/// The PCL alignment tutorial: SampleConsensusPrerejective on FPFH of every point, then
/// pcl::IterativeClosestPoint. Needs scene normals. Scored with our measure, so the comparison
/// is fair.
tracking::AlignReport AlignPclStock(const tracking::PartModel& model,
                                    const tracking::SceneCloud& scene,
                                    const tracking::AlignOptions& accept);
/// pcl::IterativeClosestPoint from an initial pose (the stock tracking update).
tracking::AlignReport RefinePclIcp(const tracking::PartModel& model,
                                   const tracking::SceneCloud& scene,
                                   const Pose& initial,
                                   const tracking::IcpOptions& icp,
                                   const tracking::AlignOptions& accept);

}  // namespace sar::bench
