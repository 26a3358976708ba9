// Sparse metric depth of one frame: points the feature tracks triangulated (mapping/'s
// GeometricRefinement::TriangulatedDepth) or the optical flow gave, used by the adaptation as a depth target
// (movedepth/net/adaptation.h). Plain data, no ownership.
#pragma once

#include <vector>

namespace movedepth {

struct SparseDepthPoint {
  float u = 0, v = 0;   // pixel of the frame's input image (x right, y down; pixel centres at integers)
  float depth_m = 0;    // metres along the camera's z axis
  float weight = 1;     // relative confidence (the ray angle's: wider baselines weigh more), > 0
  // A point of the dense two-view flow (mapping/flow_depth.h) rather than a feature track: the
  // adaptation's multi-view term (AdaptOptions::flow_points_weight) supervises only the MVS and
  // fused depths with it; the track term and the track check leave it out.
  bool multi_view_only = false;
};

// One list per frame (empty where none).
using SparseDepthFrames = std::vector<std::vector<SparseDepthPoint>>;

}  // namespace movedepth
