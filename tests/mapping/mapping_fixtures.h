// Shared fixtures of the mapping tests: the synthetic sample's frames, dense GT depth and poses.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <tuple>

#include "movedepth/core/file_util.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/odometry.h"
#include "movedepth/mapping/pose_graph.h"
#include "movedepth/mapping/scale.h"
#include "test_util.h"

namespace movedepth::mapping_test {

inline std::string SampleDrive() { return std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync"; }

// The sample's dense ground-truth depth of frame i (metres).
inline Result<cv::Mat> SampleGtDepth(int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "/%010d.png", i);
  return ReadDepthPng(SampleDrive() + "/proj_depth/groundtruth/image_02" + name);
}

// Frame i of the sample: its colour image, dense GT depth (metres) and GT world_from_cam.
struct SampleFrame {
  cv::Mat image, gt;
  Pose3 pose = Pose3::Identity();
};
inline SampleFrame LoadSampleFrame(FrameSource& src, int i) {
  SampleFrame s;
  auto f = src.Read(i);
  auto gt = SampleGtDepth(i);
  auto pose = src.GroundTruthWorldFromCam(i);
  EXPECT_TRUE(f.ok() && gt.ok() && pose.has_value()) << "sample frame " << i;
  if (f.ok()) s.image = f->image;
  if (gt.ok()) s.gt = *gt;
  if (pose) s.pose = *pose;
  return s;
}

inline std::vector<MapPoint> Finish(MapFuser& f) {
  Result<std::vector<MapPoint>> r = f.Finalize();
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? *std::move(r) : std::vector<MapPoint>{};
}
}  // namespace movedepth::mapping_test
