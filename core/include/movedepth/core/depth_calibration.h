// A depth map's calibration against reference depths of the same sequence: the feature tracks
// triangulated over the whole video (SparseDepthPoint) against the network's depth at their pixels.
//
// The correction is a function of the predicted depth alone, the same for every frame: in log
// depth, a piecewise-linear curve through the weighted median of log(reference / predicted) of
// equal-count bins of the predicted depth, flat beyond the first and last bins' centres. A frame's
// few points cannot fit a curve (their spread is the network's error at corners, often on depth
// edges); the whole video's thousands can. It corrects a depth-dependent bias (e.g. far depth
// compressed), not a frame's error. Plain data; no ownership.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/sparse_depth.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct DepthCalibrationOptions {
  // Off: measured in the README (session 24), no better on the synthetic drives.
  bool enabled = false;
  int min_points = 500;         // fewer usable points: no correction (the reason says so)
  int points_per_bin = 300;     // at least this many points a bin ...
  int max_bins = 12;            // ... and at most this many bins
  double max_correction = 0.5;  // |log factor| of any knot at most this (0.5: x0.61 .. x1.65)
  // true: the correction's weighted median over the points is 1, so it changes the depth's
  // shape, not its scale (the scale stays the odometry's: speed or camera height).
  bool keep_scale = true;

  // Ranges; messages name `context`.<key> (the reconstruct YAML's depth_calibration.* keys).
  Status Validate(const std::string& context = "depth_calibration") const;
};

// One point: the predicted depth at its pixel and the reference depth, metres (both > 0).
struct DepthCalibrationSample {
  float predicted_m = 0, reference_m = 0;
  float weight = 1;  // > 0
};

struct DepthCalibration {
  // Knots in increasing predicted depth (metres) and the factor there (reference / predicted).
  // Empty: the identity.
  std::vector<double> knot_depth_m, knot_factor;
  std::vector<int> knot_points;  // points in each knot's bin
  int points = 0;                // usable points fitted
  double median_factor = 1.0;    // weighted median of reference / predicted before keep_scale
  std::string note;              // why it is the identity, if it is

  bool identity() const { return knot_depth_m.empty(); }
  // The corrected depth of a predicted one (metres; <= 0 and non-finite pass through).
  double Apply(double depth_m) const;
  // Every pixel of a CV_32F depth map in metres, in place.
  void ApplyInPlace(cv::Mat& depth_m) const;
};

// Fits the curve (see the file comment). Samples with a non-positive or non-finite depth or weight
// are skipped. Never fails: too few points give the identity with `note`.
DepthCalibration FitDepthCalibration(const std::vector<DepthCalibrationSample>& samples,
                                     const DepthCalibrationOptions& options);

// The samples of one frame: `depth_m` (CV_32F, metres, the frame's input size) at each point's
// nearest pixel; points outside the image or on a pixel without depth are skipped.
void AppendDepthCalibrationSamples(const cv::Mat& depth_m,
                                   const std::vector<SparseDepthPoint>& points,
                                   std::vector<DepthCalibrationSample>* samples);

}  // namespace movedepth
