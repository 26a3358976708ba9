// Correcting a frame's network depth with the feature tracks triangulated in it
// (GeometricRefinement::TriangulatedDepth): a per-frame power law in metres,
// D' = D x exp(c + (a - 1) (log D - log pivot)), fitted robustly to the points (Huber IRLS of
// the network's log depth on the points', inverted: the points are the better measurement), and
// applied only where it predicts points it was not fitted to better than the
// uncorrected depth does (two-fold cross-validation over the points; the same check picks
// between the power law and a scale alone, a = 1). The network's depth is monocular-shaped: measured on KITTI 0013 it comes out short by
// a factor growing with distance (0.97 near, 0.83 beyond 40 m), a low-frequency error that a
// power law captures; the tracks measure depth by triangulation (AbsRel 0.05 there).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/sparse_depth.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct TrackDepthCorrectionOptions {
  bool enabled = false;
  int min_points = 30;             // points with a valid network depth; fewer: the frame is left alone
  double max_exponent_delta = 0.3; // |a - 1| is clamped to this
  double max_log_scale = 0.3;      // |c| (the log factor at the points' median depth) is clamped to this
  double huber_log = 0.05;         // Huber threshold of the fit's residual (log depth: ~5 %)
  bool fit_exponent = true;        // false: a scale alone (a = 1) is the only candidate

  // Ranges; messages name `context`.<key>.
  Status Validate(const std::string& context = "depth_correction") const;
};

// One frame's fit. Residuals are weighted mean |log D - E[log D | log z]| over the points, in the
// network's log depth (before: E = log z, no correction; after: the fit's). The cross-validated figures are each half's points
// predicted by the fit to the other half.
struct TrackDepthFit {
  int points = 0;          // points used (valid depth at their pixel)
  double exponent = 1.0;   // a
  double log_scale = 0.0;  // c: log of the factor at the pivot
  double pivot_m = 0.0;    // the network depth the fit maps to the points' weighted median depth
  double residual_before = 0.0, residual_after = 0.0;
  double cv_residual_before = 0.0, cv_residual_after = 0.0;
  bool applied = false;    // points >= min_points and the cross-validated residual improved
  std::string note;        // why not applied ("" where applied)
};

// Fits the correction of `depth_m` (CV_32F metres, 0 or non-finite = none) to `points` (pixels of
// the same image; weights > 0). Never fails: a frame without enough points gets applied = false.
TrackDepthFit FitTrackDepthCorrection(const cv::Mat& depth_m, const std::vector<SparseDepthPoint>& points,
                                      const TrackDepthCorrectionOptions& o);

// depth_m corrected by `fit` (a new image; pixels without depth stay 0). Where !fit.applied, a
// copy of depth_m.
cv::Mat ApplyTrackDepthCorrection(const cv::Mat& depth_m, const TrackDepthFit& fit);

}  // namespace movedepth
