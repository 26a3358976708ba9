// Metric scale for monocular depth and pose (network units -> metres).
//
//   camera height: fit the ground plane (RANSAC, PCL) to back-projected depth in the lower image
//                  region; scale = known camera height (m) / estimated height (network units);
//   known speed:   scale = speed (m/s) * dt (s) / |t| (network units per frame).
// Per-frame estimates are noisy; ScaleSmoother keeps a robust running estimate (median of a window).
#pragma once

#include <deque>
#include <optional>
#include <string>
#include <vector>
#include <opencv2/core.hpp>

#include "movedepth/core/camera.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct GroundPlaneOptions {
  double lower_fraction = 0.35;  // use the lowest 35% of the image rows
  int pixel_stride = 4;
  double inlier_threshold = 0.02;  // relative to the median depth of the region
  double refine_threshold = 0.004; // narrow band (relative) of the least-squares refinement
  int refine_rounds = 3;
  int max_iterations = 200;
  double min_inlier_ratio = 0.3;
  double max_tilt_deg = 25.0;      // the plane normal must be within this of the camera's -y (up)
};

struct GroundPlane {
  Eigen::Vector3d normal;  // unit, pointing up (towards the camera; camera y is down)
  double height = 0;       // distance camera centre -> plane, depth units
  int inliers = 0, points = 0;
};

// Fails (kNotFound) when no plausible ground plane is found (too few points, too tilted, too few
// inliers): the caller skips that frame's estimate.
Result<GroundPlane> FitGroundPlane(const cv::Mat& depth, const Intrinsics& k, const GroundPlaneOptions& options = {});

// Metres per network unit from a known speed: speed * dt / |t|. nullopt when |t| is ~0, dt <= 0 or
// the speed is not above `min_speed_mps` (a static camera: its translation is noise).
std::optional<double> ScaleFromSpeed(double speed_mps, double dt_s, double translation_norm_units,
                                     double min_speed_mps);

// A user's speed log: CSV lines "timestamp_s,speed_mps" (seconds on the frames' clock, metres per
// second; a header line and '#' comments are skipped). Speeds are interpolated linearly between
// samples; outside the logged time span there is no speed. Errors name the file and line
// (non-numeric or negative values, timestamps that do not increase, fewer than 2 samples).
class SpeedLog {
 public:
  static Result<SpeedLog> Load(const std::string& path);
  std::optional<double> At(double timestamp_s) const;
  size_t size() const { return t_.size(); }
  double first_s() const { return t_.front(); }
  double last_s() const { return t_.back(); }

 private:
  std::vector<double> t_, v_;
};

class ScaleSmoother {
 public:
  explicit ScaleSmoother(int window = 15) : window_(window) {}
  void Add(double scale);
  // The median of the window; `fallback` before any estimate.
  double Current(double fallback) const;
  int count() const { return static_cast<int>(values_.size()); }

 private:
  int window_;
  std::deque<double> values_;
};

}  // namespace movedepth
