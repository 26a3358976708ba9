// Fusing per-frame depth into one coloured point cloud of the drive.
//
// Confident pixels (uncertainty below a threshold, depth within limits; metres) are back-projected,
// moved to the world frame by world_from_cam and accumulated in voxels, weighted by confidence
// (1 - U) / depth^2. Voxels far from the camera are flushed (finished) as the drive goes on and
// binned in square x-z tiles; with `spill_dir` set the finished tiles go to disk, so memory is
// bounded by the voxels near the camera plus, while finalizing, `threads` tiles (their points,
// the neighbours within the margin and one kd-tree each), however long the drive. Finalizing
// removes statistical outliers tile by tile (FLANN kd-trees) and streams the map out: into PLY/PCD
// files (FinalizeToFiles) or a vector (Finalize). PCL and FLANN types stay in the implementation.
// A MapFuser is not thread-safe (one caller at a time); it uses `threads` threads inside.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/map_point.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct FusionOptions {
  double voxel_m = 0.10;
  double min_depth_m = 1.0;
  // Depth beyond this is not fused (metres). 20 m: a forward-moving camera sees most surfaces
  // again from closer, and far depth is the least accurate (F-score at 0.5 m on held-out synthetic
  // drives, README "Fusing only the near depth").
  double max_depth_m = 20.0;
  double max_uncertainty = 0.8;  // skip pixels with U above this (U = weight of mono depth)
  int pixel_stride = 2;
  double flush_distance_m = 60.0;  // metres: voxels this far from the camera are finished
  int outlier_neighbours = 16;     // k of the statistical outlier removal (0 = off)
  double outlier_std = 2.0;        // multiples of the standard deviation (dimensionless, > 0)
  // Outlier removal in square tiles (x-z, metres) with a margin (metres, in [0, tile)), in
  // parallel: PCL's rule (mean distance to the k nearest neighbours above the global mean +
  // outlier_std standard deviations) with one kd-tree per tile. Two differences from PCL's
  // whole-map filter: neighbours farther than the margin outside a tile are not seen (a point
  // near a border may keep a slightly larger mean distance), and a point with fewer than k
  // neighbours in reach is removed. 0 = PCL's StatisticalOutlierRemoval over the whole map,
  // which holds the whole map in memory even with spill_dir.
  double outlier_tile_m = 40.0;
  double outlier_margin_m = 2.0;
  int threads = 2;
  bool confidence_weighting = true;  // false: every pixel weighs 1
  // Empty: finished points stay in memory. Otherwise a folder (created if missing) in which the
  // fuser makes a fresh private subfolder (.movedepth_fusion_XXXXXX) for its tile files: about
  // 20 bytes per finished point, 20 more per point within the margin of a tile border, 4 per
  // point for the outlier statistics. Tiles are deleted as they are written out and the folder
  // with the fuser; a killed process leaves it behind (a later run never reuses it).
  std::string spill_dir;
};

// Checks the options (positive sizes, depth limits in order, margin < tile, ...); MapFuser reports
// the same error from its first AddFrame / Finalize.
Status ValidateFusionOptions(const FusionOptions& options);

struct MapSummary {
  size_t points = 0;            // written (after outlier removal)
  size_t outliers_removed = 0;
  int tiles = 0;                // x-z tiles the map was processed in
  size_t largest_tile_points = 0;  // what one tile holds: bounds the memory of finalizing
  double outlier_seconds = 0;   // neighbour statistics (pass 1)
  double write_seconds = 0;     // pass 2: counting the kept points, filtering, writing every sink
};

class MapFuser {
 public:
  explicit MapFuser(const FusionOptions& options = {});
  ~MapFuser();
  // depth_m: CV_32F metres; uncertainty: CV_32F in [0, 1] (may be empty: all confident);
  // bgr: CV_8UC3 of the same size; k: intrinsics of these images; world_from_cam in metres.
  // Errors: invalid options, mismatched images, a non-finite pose, a map beyond the voxel key
  // range, a spill that cannot be written (after which the fuser refuses every further call).
  Status AddFrame(const cv::Mat& depth_m, const cv::Mat& uncertainty, const cv::Mat& bgr, const Intrinsics& k,
                  const Pose3& world_from_cam);
  // Finishes the map and returns it whole. Finalizing happens once: the map is consumed, also
  // when it fails, and AddFrame or a second finalize fail afterwards. Errors: spill files that
  // cannot be written or read.
  Result<std::vector<MapPoint>> Finalize();
  // Finishes the map and streams it, tile by tile, into every file of `paths` (.ply or .pcd, see
  // WritePly/WritePcd), never holding it whole. Every file is created (under a temporary name)
  // before any work, so a bad extension or folder fails first, with the path in the message;
  // all are written and synced before the first is renamed into place, so a failure while
  // writing replaces none. `sample`, if given, is cleared and receives every k-th written point,
  // k chosen so that at most `sample_max` come back (0 = all).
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
