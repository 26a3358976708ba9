// Fusing per-frame depth into one coloured point cloud of the drive.
//
// Confident pixels (uncertainty below a threshold, depth within limits; metres) are back-projected,
// moved to the world frame by world_from_cam and accumulated in voxels, weighted by confidence
// (1 - U) / depth^2. Voxels far behind the camera are flushed (finished) as the drive goes on, so
// memory stays bounded by the neighbourhood of the camera plus the finished points. Finalize()
// removes statistical outliers (PCL) and returns the map. PCL types stay in the implementation.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct MapPoint {
  Eigen::Vector3f position;  // world frame, metres
  uint8_t r = 0, g = 0, b = 0;
  float confidence = 0;      // summed fusion weight of the voxel
};

struct FusionOptions {
  double voxel_m = 0.10;
  double min_depth_m = 1.0;
  double max_depth_m = 40.0;
  double max_uncertainty = 0.8;  // skip pixels with U above this (U = weight of mono depth)
  int pixel_stride = 2;
  double flush_distance_m = 60.0;  // voxels this far from the camera are finished
  int outlier_neighbours = 16;     // statistical outlier removal (0 = off)
  double outlier_std = 2.0;
  // Outlier removal in square tiles (x-z, metres) with a margin, in parallel: PCL's rule (mean
  // distance to the k nearest neighbours above the global mean + outlier_std standard deviations)
  // with one small kd-tree per tile. 0 = PCL's StatisticalOutlierRemoval over the whole map.
  double outlier_tile_m = 40.0;
  double outlier_margin_m = 2.0;
  int threads = 2;
  bool confidence_weighting = true;  // false: every pixel weighs 1
};

class MapFuser {
 public:
  explicit MapFuser(const FusionOptions& options = {});
  ~MapFuser();
  // depth_m: CV_32F metres; uncertainty: CV_32F in [0, 1] (may be empty: all confident);
  // bgr: CV_8UC3 of the same size; k: intrinsics of these images.
  Status AddFrame(const cv::Mat& depth_m, const cv::Mat& uncertainty, const cv::Mat& bgr, const Intrinsics& k,
                  const Pose3& world_from_cam);
  std::vector<MapPoint> Finalize();
  size_t active_voxels() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Voxel downsampling of a map: points in the same voxel (metres, world axes) become one point at
// their confidence-weighted mean position and colour, with the summed confidence (the fusion's
// own rule; PCL's VoxelGrid neither weights nor keeps the confidence). Fails on voxel_m <= 0.
Result<std::vector<MapPoint>> DownsampleMap(const std::vector<MapPoint>& points, double voxel_m);

// Keeps the points inside the axis-aligned box [min, max] (world frame, metres, inclusive).
std::vector<MapPoint> CropMap(const std::vector<MapPoint>& points, const Eigen::Vector3f& min,
                              const Eigen::Vector3f& max);

// Binary little-endian PLY (x y z float, red green blue uchar, confidence float) and binary PCD,
// written atomically through PCL.
Status WritePly(const std::string& path, const std::vector<MapPoint>& points);
Status WritePcd(const std::string& path, const std::vector<MapPoint>& points);
Result<std::vector<MapPoint>> ReadPly(const std::string& path);
Result<std::vector<MapPoint>> ReadPcd(const std::string& path);

}  // namespace movedepth
