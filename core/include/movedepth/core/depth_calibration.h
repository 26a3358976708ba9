// A depth map's calibration against reference depths of the same sequence: the feature tracks
// triangulated over the whole video (SparseDepthPoint) against the network's depth at their pixels.
//
// Two corrections, each optional (DepthCalibrationOptions):
// - The curve: a function of the predicted depth alone, the same for every frame. In log depth, a
//   piecewise-linear curve through the weighted median of log(reference / predicted) of
//   equal-count bins of the predicted depth, flat beyond the first and last bins' centres. It
//   corrects a depth-dependent bias (e.g. far depth compressed), not a frame's error.
// - The local correction (the default): each frame by its own points, spread edge-aware over the
//   frame's colours (ApplyLocalCorrection). It corrects what the network misses around a point
//   (thin structures, small objects), and leaves alone what is far from every point. reconstruct
//   adds each frame's optical-flow points (mapping/flow_depth.h) to its tracks here.
// Plain data; no ownership.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/sparse_depth.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct DepthCalibrationOptions {
  // On (session 26): the local correction below, the curve off (README). Needs the feature tracks
  // (reconstruct's geometry stage); without them it is skipped.
  bool enabled = true;
  int min_points =
      500;  // fewer usable points: no curve (the local correction still runs) (the reason says so)
  int points_per_bin = 300;     // at least this many points a bin ...
  int max_bins = 12;            // ... and at most this many bins
  double max_correction = 0.5;  // |log factor| of any knot at most this (0.5: x0.61 .. x1.65)
  // true: the correction's weighted median over the points is 1, so it changes the depth's
  // shape, not its scale (the scale stays the odometry's: speed or camera height).
  bool keep_scale = true;
  // The curve above; false = the local correction alone (the default: the curve measured no
  // better on the synthetic drives, README session 24).
  bool curve = false;
  // A local correction of each frame after the curve (0 = off). The log ratio reference / depth
  // at the frame's points is spread over the frame by an edge-aware smoother guided by the frame's
  // colours (OpenCV's fast global smoother: `local_lambda` its smoothness, `local_sigma_color` the
  // colour difference, in 8-bit levels, across which it stops), normalised by the points' spread
  // weight, and added to the log depth with confidence 1 - exp(-spread / one point's own peak).
  // Aimed at thin structures and small objects the network misses at its input size: the points
  // on them correct the pixels of their colour around them, and nothing far from any point moves.
  // With keep_scale the ratios are first divided by the video's median (the shape changes, not
  // the scale); each |log ratio| is clamped to max_correction.
  // Measured (README, session 26), seeds 2003 / 2002: 300 to 10,000 all help the synthetic
  // drives, 1,000 the most on average.
  double local_lambda = 1000.0;
  double local_sigma_color = 10.0;
  // |log ratio| a point may have and still agree with the depth: each point's log ratio is moved
  // this much toward 0 (a point inside the zone holds the pixels around it at their depth).
  double local_dead_zone = 0.0;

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

// What a local correction did to one frame.
struct LocalCorrectionStats {
  int points = 0;            // points used
  double mean_abs_log = 0;   // mean |log(corrected / depth)| over the pixels with depth
  double changed_share = 0;  // share of those pixels changed by more than 5 %
};

// The local correction (DepthCalibrationOptions::local_*) of one frame, in place: `depth_m`
// CV_32F metres (0 = no depth, left alone), `image` the frame, 8-bit BGR of the same size, the
// points in that image's pixels; each point's ratio reference / depth is divided by `scale` first
// (with keep_scale, the video's median: the video's scale stays, a region's moves to its points).
// Points with a non-finite field, outside the image or on a pixel without depth are skipped. No
// usable point: nothing changes. An isolated point on a flat image gets confidence 1 - 1/e.
LocalCorrectionStats ApplyLocalCorrection(const cv::Mat& image,
                                          const std::vector<SparseDepthPoint>& points, double scale,
                                          const DepthCalibrationOptions& options, cv::Mat* depth_m);

}  // namespace movedepth
