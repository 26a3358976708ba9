// Fusing per-frame depth into one coloured point cloud of the drive.
//
// Confident pixels (uncertainty below a threshold, depth within limits; metres) are back-projected,
// moved to the world frame by world_from_cam and accumulated in voxels, weighted by confidence
// (1 - U) / depth^2. Voxels far behind the camera are flushed (finished) as the drive goes on and
// binned in square x-z tiles; with `spill_dir` set the finished tiles go to disk, so memory stays
// bounded by the neighbourhood of the camera and one tile, however long the drive. Finalizing
// removes statistical outliers tile by tile (PCL kd-trees) and streams the map out: into PLY/PCD
// files (FinalizeToFiles) or a vector (Finalize). PCL types stay in the implementation.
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
  // Empty: finished points stay in memory. Otherwise a folder (created if missing) in which the
  // fuser makes a private subfolder for its tile files; it is deleted with the fuser.
  std::string spill_dir;
};

struct MapSummary {
  size_t points = 0;            // written (after outlier removal)
  size_t outliers_removed = 0;
  int tiles = 0;                // x-z tiles the map was processed in
  size_t largest_tile_points = 0;  // what one tile holds: bounds the memory of finalizing
  double outlier_seconds = 0;   // neighbour statistics (pass 1)
  double write_seconds = 0;     // filtering and writing every sink (pass 2)
};

class MapFuser {
 public:
  explicit MapFuser(const FusionOptions& options = {});
  ~MapFuser();
  // depth_m: CV_32F metres; uncertainty: CV_32F in [0, 1] (may be empty: all confident);
  // bgr: CV_8UC3 of the same size; k: intrinsics of these images.
  Status AddFrame(const cv::Mat& depth_m, const cv::Mat& uncertainty, const cv::Mat& bgr, const Intrinsics& k,
                  const Pose3& world_from_cam);
  // Finishes the map (once; AddFrame and a second finalize fail afterwards) and returns it whole.
  // Errors: spill files that cannot be written or read.
  Result<std::vector<MapPoint>> Finalize();
  // Finishes the map and streams it, tile by tile, into every file of `paths` (.ply or .pcd, see
  // WritePly/WritePcd; each written atomically), never holding it whole. `sample`, if given,
  // receives every k-th written point, k chosen so that at most `sample_max` come back (0 = all).
  Result<MapSummary> FinalizeToFiles(const std::vector<std::string>& paths, std::vector<MapPoint>* sample = nullptr,
                                     size_t sample_max = 0);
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

// Binary little-endian PLY (x y z float, red green blue uchar, confidence float; the path must
// end in .ply) and binary PCD (x y z float, rgb packed uint32, confidence float; .pcd), in the
// layout PCL writes for these fields, written under a temporary name and renamed into place.
// Read back through PCL.
Status WritePly(const std::string& path, const std::vector<MapPoint>& points);
Status WritePcd(const std::string& path, const std::vector<MapPoint>& points);
Result<std::vector<MapPoint>> ReadPly(const std::string& path);
Result<std::vector<MapPoint>> ReadPcd(const std::string& path);

}  // namespace movedepth
