// `movedepth groundtruth`: KITTI velodyne depth (Eigen protocol) and OXTS / odometry poses.
#include <filesystem>
#include <nlohmann/json.hpp>

#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/trajectory_io.h"

namespace movedepth {

Status RunGroundTruth(const GroundTruthOptions& o) {
  MOVEDEPTH_ASSIGN_OR_RETURN(GtDepthConvention convention, ParseGtDepthConvention(o.convention));
  FrameSourceOptions so;
  so.path = o.input;
  so.calib_path = o.calib;
  so.camera = o.camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> source, OpenFrameSource(so));
  MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(o.out_dir, o.overwrite));

  nlohmann::json report = {{"input", o.input},
                           {"kind", SourceKindName(source->kind())},
                           {"frames", source->NumFrames()}};
  std::vector<Pose3> poses;
  std::vector<TimedPose> timed;
  for (int i = 0; i < source->NumFrames(); ++i) {
    auto p = source->GroundTruthWorldFromCam(i);
    if (!p) break;
    poses.push_back(*p);
  }
  if (!poses.empty()) {
    // Timestamps come from the image list without decoding pixels.
    if (auto* list = dynamic_cast<ImageListSource*>(source.get())) {
      for (size_t i = 0; i < poses.size(); ++i) timed.push_back({list->images()[i].timestamp_s, poses[i]});
    }
    MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(o.out_dir + "/gt_trajectory_kitti.txt", poses));
    MOVEDEPTH_RETURN_IF_ERROR(WriteTumTrajectory(
        o.out_dir + "/gt_trajectory_tum.txt", timed,
        "ground truth world_from_cam of camera " + std::to_string(o.camera) +
            " (world = that camera at frame 0)\nunits: seconds, metres; quaternion qx qy qz qw\n"
            "timestamp tx ty tz qx qy qz qw"));
  }
  report["poses"] = poses.size();

  int depth_maps = 0;
  if (auto* raw = dynamic_cast<KittiRawSource*>(source.get())) {
    const std::string depth_dir = o.out_dir + "/depth";
    std::filesystem::create_directories(depth_dir);
    VelodyneDepthOptions vo;
    vo.convention = convention;
    Progress progress("gt-depth", raw->NumFrames());
    for (int i = 0; i < raw->NumFrames(); ++i) {
      progress.Update(i + 1);
      if (!FileExists(raw->VelodynePath(i))) continue;
      MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat depth, raw->GroundTruthDepth(i, vo));
      char name[32];
      std::snprintf(name, sizeof(name), "/%010d.png", raw->FrameNumber(i));
      MOVEDEPTH_RETURN_IF_ERROR(WriteDepthPng(depth_dir + name, depth));
      ++depth_maps;
    }
    progress.Finish();
    report["depth_convention"] = GtDepthConventionName(convention);
    report["depth_png"] = "uint16, metres * 256, 0 = no point";
    report["pixel_placement"] = "published Eigen GT: (round(u) - 1, round(v) - 1), nearest wins";
  }
  report["depth_maps"] = depth_maps;
  return WriteFileAtomically(o.out_dir + "/groundtruth.json", report.dump(2) + "\n");
}

}  // namespace movedepth
