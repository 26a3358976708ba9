// Semi-dense depth of a frame from dense optical flow to another frame whose relative pose is
// known (two-view triangulation along the epipolar line), as points for the local depth
// correction (core/depth_calibration.h) beside the feature tracks.
//
// For a reference pixel p (ray x = K^-1 (p, 1)) and its flow endpoint p' in the source frame, the
// depth d along x is the one whose projection K (R x d + t) into the source comes closest to p'
// (least squares; src_from_ref = [R | t], metres). A pixel is kept where:
// - its flow comes back: |F(p) + G(p')| <= max_forward_backward_px (F ref -> src, G src -> ref,
//   G bilinear at p'; occlusions and flow errors fail);
// - p' lies on the epipolar line: |K (R x d + t) - p'| <= max_epipolar_px (moving objects and
//   flow that no static scene explains fail);
// - the parallax, the distance between that projection and the point at infinity's K R x, is at
//   least min_parallax_px (the depth's relative error is about the flow's error over the
//   parallax: near the epipole and far away it is not measurable);
// - the image gradient there is at least min_gradient (8-bit levels per pixel, Sobel / 8: flow
//   interpolated across a textureless region is not a measurement);
// - min_depth_m <= d <= max_depth_m.
// Its weight is parallax / min_parallax_px, at most 4 (the tracks weigh by ray angle the same way).
// Flow: OpenCV's DIS optical flow (medium preset) on the grey images.
// Plain data in, plain data out; no ownership; errors are returned, never thrown.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/sparse_depth.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct FlowDepthOptions {
  // reconstruct: depth_calibration.flow, on since session 27. The defaults were chosen on the
  // held-out synthetic drives (seeds 2002 and 2003, README "Depth from the optical flow").
  bool enabled = true;
  int gap = 1;  // the sources of frame t: t - gap and t + gap (frames, >= 1)
  // Also the gaps gap + 1 .. max_gap, each pair of sources on its own (its points added; a pixel
  // may then have several). max_gap >= gap (= gap: that gap alone). 3 (seeds 2003 / 2002, README):
  // 2, 3 and 4 each gain a little more than the last, at one more pair of flows per frame each.
  int max_gap = 3;
  int step_px = 4;  // one candidate pixel every step_px in x and y (>= 1)
  double min_parallax_px = 3.0;
  double max_epipolar_px = 1.0;
  double max_forward_backward_px = 1.0;
  double min_gradient = 4.0;
  double min_depth_m = 1.0, max_depth_m = 80.0;
  // A frame's point is kept only where its flows to both sources (t - gap and t + gap) give it a
  // depth and the two agree: |log(d1 / d2)| <= max_disagreement (their geometric mean is kept).
  // Measured on KITTI 0013 (README): single-source points have a long tail of gross errors (mean
  // |d / LiDAR - 1| 0.21 against a median of 0.03); points both sources agree on within 3 %, 0.047.
  double max_disagreement = 0.05;
  // Applied by the caller (reconstruct's local correction), where the network's depth is known: a
  // point is dropped where |log(point / depth)|, the video's median ratio divided out, exceeds
  // this. Flow that tracks nothing (both flows ~0 on a textureless road) agrees with itself and
  // passes every check above; on synthetic seed 2003, 10 % of the points under 10 m were 6x too
  // far that way (README).
  double max_log_ratio_to_depth = 0.5;

  // Ranges; messages name `context`.flow_<key> (reconstruct's depth_calibration.flow_* keys).
  Status Validate(const std::string& context = "depth_calibration") const;
};

struct FlowDepthStats {
  int candidates = 0;  // pixels tried
  int kept = 0;        // points returned
};

// Dense flow a -> b and b -> a (CV_32FC2, pixels, at a's size); a and b 8-bit BGR or grey of the
// same size. Fails on empty or mismatched images.
struct FlowPair {
  cv::Mat a_to_b, b_to_a;
};
Result<FlowPair> ComputeFlowPair(const cv::Mat& a, const cv::Mat& b);

// The points of the reference frame (its pixels, depth along its z axis, metres) from the flows
// between it and one source: `ref_to_src` and `src_to_ref` CV_32FC2 of the reference's size (e.g.
// ComputeFlowPair(ref, src)), `ref` the reference image (8-bit BGR or grey, for the gradient), `k`
// the intrinsics of that size, `src_from_ref` metres. A pose without translation gives no points.
// Fails on mismatched sizes or types.
Result<std::vector<SparseDepthPoint>> FlowDepthPoints(
    const cv::Mat& ref, const cv::Mat& ref_to_src, const cv::Mat& src_to_ref, const Intrinsics& k,
    const Pose3& src_from_ref, const FlowDepthOptions& options, FlowDepthStats* stats = nullptr);

// The points both lists give the same pixel (u, v equal: the same step grid), kept where their
// depths agree within o.max_disagreement (in |log|): the geometric mean of the two depths, the
// mean of their weights. Order of the result: a's.
std::vector<SparseDepthPoint> AgreeingFlowPoints(const std::vector<SparseDepthPoint>& a,
                                                 const std::vector<SparseDepthPoint>& b,
                                                 const FlowDepthOptions& options);

}  // namespace movedepth
