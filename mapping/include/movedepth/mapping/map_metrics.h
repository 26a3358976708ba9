// Accuracy of a fused map against reference points (e.g. LiDAR scans moved to the world by the
// ground-truth poses): the distance from each map point to its nearest reference point (median,
// mean; precision = fraction within a threshold) and, the other way, the fraction of reference
// points with a map point within the threshold (completeness). Points in metres, one world frame.
// FLANN stays in the implementation.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "movedepth/core/status.h"

namespace movedepth {

struct MapAccuracyOptions {
  std::vector<double> thresholds_m = {0.2, 0.5};
  size_t max_map_points = 2000000;  // larger maps are thinned (every k-th point) first
};

struct MapAccuracy {
  size_t map_points = 0, reference_points = 0;  // as used (after thinning)
  double median_m = 0, mean_m = 0;             // map point -> nearest reference point
  std::vector<double> thresholds_m, precision, completeness;  // fractions in [0, 1], per threshold
};

// Fails on an empty map or reference, or a non-positive threshold.
Result<MapAccuracy> ComputeMapAccuracy(const std::vector<Eigen::Vector3f>& map,
                                       const std::vector<Eigen::Vector3f>& reference,
                                       const MapAccuracyOptions& options = {});

}  // namespace movedepth
