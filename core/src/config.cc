#include "movedepth/core/config.h"

#include <yaml-cpp/yaml.h>

#include "movedepth/core/file_util.h"
#include "movedepth/core/yaml_fields.h"

namespace movedepth {


Result<IntrinsicsFile> LoadIntrinsicsYaml(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  YamlFields f(root, path);
  IntrinsicsFile out;
  Intrinsics& k = out.intrinsics;
  constexpr double kBig = 1e6;
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("fx", &k.fx, 1e-6, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("fy", &k.fy, 1e-6, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("cx", &k.cx, -kBig, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("cy", &k.cy, -kBig, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("width", &k.width, 1, 100000, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("height", &k.height, 1, 100000, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("fps", &out.fps, 1e-3, 1e4));
  MOVEDEPTH_RETURN_IF_ERROR(f.CheckNoUnknownKeys());
  return out;
}

Status WriteIntrinsicsYaml(const std::string& path, const IntrinsicsFile& file) {
  YAML::Emitter e;
  e.SetDoublePrecision(12);
  e << YAML::Comment("pinhole intrinsics of the frames as stored (pixels; pixel centres at integers)");
  e << YAML::BeginMap;
  e << YAML::Key << "fx" << YAML::Value << file.intrinsics.fx;
  e << YAML::Key << "fy" << YAML::Value << file.intrinsics.fy;
  e << YAML::Key << "cx" << YAML::Value << file.intrinsics.cx;
  e << YAML::Key << "cy" << YAML::Value << file.intrinsics.cy;
  e << YAML::Key << "width" << YAML::Value << file.intrinsics.width;
  e << YAML::Key << "height" << YAML::Value << file.intrinsics.height;
  e << YAML::Key << "fps" << YAML::Value << file.fps;
  e << YAML::EndMap;
  return WriteFileAtomically(path, std::string(e.c_str()) + "\n");
}

Result<ReconstructConfig> LoadReconstructConfig(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  ReconstructConfig c;
  YamlFields top(root, path);
  {
    MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields in, top.Child("input"));
    MOVEDEPTH_RETURN_IF_ERROR(in.String(
        "kind", &c.input.kind, {"auto", "kitti_raw", "kitti_odometry", "image_folder", "video"}));
    MOVEDEPTH_RETURN_IF_ERROR(in.Int("camera", &c.input.camera, 0, 3));
    std::string policy = c.input.on_bad_frame == BadFramePolicy::kSkip ? "skip" : "stop";
    MOVEDEPTH_RETURN_IF_ERROR(in.String("on_bad_frame", &policy, {"stop", "skip"}));
    c.input.on_bad_frame = policy == "skip" ? BadFramePolicy::kSkip : BadFramePolicy::kStop;
    MOVEDEPTH_RETURN_IF_ERROR(in.Int("first_frame", &c.input.first_frame, 0, 100000000));
    MOVEDEPTH_RETURN_IF_ERROR(in.Int("max_frames", &c.input.max_frames, 0, 100000000));
    MOVEDEPTH_RETURN_IF_ERROR(in.CheckNoUnknownKeys());
  }
  {
    MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields sc, top.Child("scale"));
    MOVEDEPTH_RETURN_IF_ERROR(sc.String("source", &c.scale.source, {"auto", "speed", "camera_height"}));
    MOVEDEPTH_RETURN_IF_ERROR(sc.Double("camera_height_m", &c.scale.camera_height_m, 0.1, 10));
    MOVEDEPTH_RETURN_IF_ERROR(sc.Double("static_speed_mps", &c.scale.static_speed_mps, 0, 5));
    MOVEDEPTH_RETURN_IF_ERROR(sc.Int("smoothing_window", &c.scale.smoothing_window, 1, 1000));
    MOVEDEPTH_RETURN_IF_ERROR(sc.Double("fallback_ratio", &c.scale.fallback_ratio, 1e-6, 1e6));
    MOVEDEPTH_RETURN_IF_ERROR(sc.String("speed_csv", &c.scale.speed_csv, {}));
    MOVEDEPTH_RETURN_IF_ERROR(sc.CheckNoUnknownKeys());
    MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields m, top.Child("mapping"));
    MOVEDEPTH_RETURN_IF_ERROR(m.Bool("pose_graph", &c.mapping.pose_graph));
    MOVEDEPTH_RETURN_IF_ERROR(m.Bool("skip_edges", &c.mapping.skip_edges));
    MOVEDEPTH_RETURN_IF_ERROR(m.Double("voxel_m", &c.mapping.voxel_m, 0.005, 10));
    MOVEDEPTH_RETURN_IF_ERROR(m.Double("min_depth_m", &c.mapping.min_depth_m, 0, 1000));
    MOVEDEPTH_RETURN_IF_ERROR(m.Double("max_depth_m", &c.mapping.max_depth_m, 0.1, 1000));
    MOVEDEPTH_RETURN_IF_ERROR(m.Double("max_uncertainty", &c.mapping.max_uncertainty, 0, 1));
    MOVEDEPTH_RETURN_IF_ERROR(m.Int("pixel_stride", &c.mapping.pixel_stride, 1, 64));
    MOVEDEPTH_RETURN_IF_ERROR(m.Int("outlier_neighbours", &c.mapping.outlier_neighbours, 0, 256));
    MOVEDEPTH_RETURN_IF_ERROR(m.Double("outlier_std", &c.mapping.outlier_std, 0.1, 100));
    MOVEDEPTH_RETURN_IF_ERROR(m.Double("outlier_tile_m", &c.mapping.outlier_tile_m, 5, 10000));
    MOVEDEPTH_RETURN_IF_ERROR(m.CheckNoUnknownKeys());
    MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields r, top.Child("render"));
    MOVEDEPTH_RETURN_IF_ERROR(r.Bool("depth_video", &c.render.depth_video));
    MOVEDEPTH_RETURN_IF_ERROR(r.Bool("flythrough", &c.render.flythrough));
    MOVEDEPTH_RETURN_IF_ERROR(r.Int("video_height", &c.render.video_height, 32, 4096));
    MOVEDEPTH_RETURN_IF_ERROR(r.Int("flythrough_width", &c.render.flythrough_width, 32, 8192));
    MOVEDEPTH_RETURN_IF_ERROR(r.Int("flythrough_height", &c.render.flythrough_height, 32, 8192));
    MOVEDEPTH_RETURN_IF_ERROR(r.Double("point_size", &c.render.point_size, 0.5, 64));
    MOVEDEPTH_RETURN_IF_ERROR(r.CheckNoUnknownKeys());
  }
  MOVEDEPTH_RETURN_IF_ERROR(top.Int("threads", &c.threads, 1, 1024));
  std::string gt = GtDepthConventionName(c.gt_depth);
  MOVEDEPTH_RETURN_IF_ERROR(top.String("gt_depth", &gt, {"lidar_forward", "camera_z"}));
  c.gt_depth = ParseGtDepthConvention(gt).value();
  MOVEDEPTH_RETURN_IF_ERROR(top.CheckNoUnknownKeys());
  return c;
}

std::string ReconstructConfigToYaml(const ReconstructConfig& c) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "input" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "kind" << YAML::Value << c.input.kind;
  e << YAML::Key << "camera" << YAML::Value << c.input.camera;
  e << YAML::Key << "on_bad_frame" << YAML::Value
    << (c.input.on_bad_frame == BadFramePolicy::kSkip ? "skip" : "stop");
  e << YAML::Key << "first_frame" << YAML::Value << c.input.first_frame;
  e << YAML::Key << "max_frames" << YAML::Value << c.input.max_frames;
  e << YAML::EndMap;
  e << YAML::Key << "scale" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "source" << YAML::Value << c.scale.source;
  e << YAML::Key << "camera_height_m" << YAML::Value << c.scale.camera_height_m;
  e << YAML::Key << "static_speed_mps" << YAML::Value << c.scale.static_speed_mps;
  e << YAML::Key << "smoothing_window" << YAML::Value << c.scale.smoothing_window;
  e << YAML::Key << "fallback_ratio" << YAML::Value << c.scale.fallback_ratio;
  e << YAML::Key << "speed_csv" << YAML::Value << c.scale.speed_csv;
  e << YAML::EndMap;
  e << YAML::Key << "mapping" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "pose_graph" << YAML::Value << c.mapping.pose_graph;
  e << YAML::Key << "skip_edges" << YAML::Value << c.mapping.skip_edges;
  e << YAML::Key << "voxel_m" << YAML::Value << c.mapping.voxel_m;
  e << YAML::Key << "min_depth_m" << YAML::Value << c.mapping.min_depth_m;
  e << YAML::Key << "max_depth_m" << YAML::Value << c.mapping.max_depth_m;
  e << YAML::Key << "max_uncertainty" << YAML::Value << c.mapping.max_uncertainty;
  e << YAML::Key << "pixel_stride" << YAML::Value << c.mapping.pixel_stride;
  e << YAML::Key << "outlier_neighbours" << YAML::Value << c.mapping.outlier_neighbours;
  e << YAML::Key << "outlier_std" << YAML::Value << c.mapping.outlier_std;
  e << YAML::Key << "outlier_tile_m" << YAML::Value << c.mapping.outlier_tile_m;
  e << YAML::EndMap;
  e << YAML::Key << "render" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "depth_video" << YAML::Value << c.render.depth_video;
  e << YAML::Key << "flythrough" << YAML::Value << c.render.flythrough;
  e << YAML::Key << "video_height" << YAML::Value << c.render.video_height;
  e << YAML::Key << "flythrough_width" << YAML::Value << c.render.flythrough_width;
  e << YAML::Key << "flythrough_height" << YAML::Value << c.render.flythrough_height;
  e << YAML::Key << "point_size" << YAML::Value << c.render.point_size;
  e << YAML::EndMap;
  e << YAML::Key << "threads" << YAML::Value << c.threads;
  e << YAML::Key << "gt_depth" << YAML::Value << GtDepthConventionName(c.gt_depth);
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace movedepth
