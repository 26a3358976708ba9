// Multi-view geometric consistency of per-frame depth maps, the check MVS fusion uses before it
// back-projects depth into a map (MVSNet, PatchmatchNet, COLMAP's fusion): a pixel of the
// reference frame is kept only where enough neighbouring frames' depth maps agree with it.
//
// For a reference pixel p with depth d: X = world_from_ref * K^-1 (p, 1) d is projected into a
// neighbour (pixel q, depth z); the neighbour's depth d_n at q (bilinear over its four pixels,
// which must all have depth) is back-projected from q and projected into the reference again
// (pixel p', depth d'). The neighbour agrees when the round trip comes back within
// `max_reprojection_px` of p and |d' - d| / d is at most `max_relative_depth_error`. Depth that flickers from frame to frame (moving objects, depth
// edges, far textureless regions) fails the check; depth the neighbours reproduce passes.
// All depth maps are CV_32F metres of the same size, 0 (or below 1e-3) = no depth; poses are
// world_from_cam in metres; `k` is the intrinsics of these images.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

// The defaults are reconstruct's (configs/reconstruct.yaml), chosen on held-out synthetic drives
// (seeds 2001 and 2002, their exact depth as the reference; README "Map fusion keeps what the
// neighbours reproduce").
struct ConsistencyOptions {
  int window = 2;                          // neighbours on each side of a frame (0 = check off)
  int min_views = 2;                       // neighbours that must agree (>= 1)
  double max_reprojection_px = 2.0;        // round-trip distance in the reference, pixels (> 0)
  double max_relative_depth_error = 0.03;  // |d' - d| / d (dimensionless, > 0)
  int pixel_stride = 1;                    // only every stride-th pixel in x and y is checked (others: 0)
  int threads = 2;
};

// Checks the options; the error names the key (mapping.consistency_*).
Status ValidateConsistencyOptions(const ConsistencyOptions& o);

// One neighbouring view: its depth map (not owned: must outlive the call) and pose.
struct DepthView {
  const cv::Mat* depth_m = nullptr;
  Pose3 world_from_cam;
};

// Pixels (on the stride) with depth that were checked, and those kept.
struct ConsistencyCounts {
  size_t checked = 0, kept = 0;
};

// Returns CV_8U of ref's size: 255 where at least min_views of `neighbours` agree, else 0 (also
// where ref has no depth and at the pixels the stride skips). Fewer neighbours than min_views:
// every pixel is 0. `counts` (optional) gets the pixels checked and kept. Errors: invalid
// options, depth maps of the wrong type or size, a non-finite pose.
Result<cv::Mat> GeometricConsistencyMask(const cv::Mat& ref_depth_m, const Pose3& world_from_ref,
                                         const std::vector<DepthView>& neighbours, const Intrinsics& k,
                                         const ConsistencyOptions& o, ConsistencyCounts* counts = nullptr);

}  // namespace movedepth
