// `movedepth render DIR`: the videos of a reconstruction, re-rendered with other settings.
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "movedepth/apps/output_layout.h"
#include "movedepth/viz/map_video.h"
#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/viz/colormap.h"
#include "movedepth/viz/video.h"

namespace movedepth {
namespace {

namespace fs = std::filesystem;

// Frames go to an MP4 or to a folder of PNGs.
class FrameSink {
 public:
  static Result<std::unique_ptr<FrameSink>> Open(const RenderOptions& o, const std::string& out, double fps,
                                                 cv::Size size) {
    auto s = std::unique_ptr<FrameSink>(new FrameSink);
    if (o.format == "png") {
      MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(out, o.overwrite));
      s->folder_ = out;
    } else {
      MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputFile(out, o.overwrite));
      MOVEDEPTH_ASSIGN_OR_RETURN(s->mp4_, Mp4Writer::Open(out, fps, size));
    }
    return s;
  }
  Status Write(int index, const cv::Mat& frame) {
    if (mp4_) return mp4_->Write(frame);
    return WriteImageAtomically(folder_ + "/" + FrameFileName(index, "png"), frame);
  }
  Status Close() { return mp4_ ? mp4_->Close() : Status::Ok(); }

 private:
  std::unique_ptr<Mp4Writer> mp4_;
  std::string folder_;
};

Status RenderDepthVideo(const RenderOptions& o, const ReconstructLayout& layout, const SummaryInput& in,
                        const std::string& out) {
  FrameSourceOptions so;
  so.path = in.path;
  so.calib_path = in.calib;
  so.camera = in.camera;
  so.kind = in.kind;
  const std::vector<int>& indices = in.source_indices;
  Result<std::unique_ptr<FrameSource>> source = OpenFrameSource(so);
  if (!source.ok()) return source.status().WithContext("the depth video needs the input frames named in summary.json");
  const int n = static_cast<int>(indices.size());
  const int last = o.last < 0 ? n - 1 : std::min(o.last, n - 1);
  if (o.first > last) return InvalidArgument("--first " + std::to_string(o.first) + " is past the last frame " + std::to_string(n - 1));
  Progress progress("render depth", last - o.first + 1);
  progress.set_enabled(o.progress);
  std::unique_ptr<FrameSink> sink;
  for (int j = o.first; j <= last; ++j) {
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, (*source)->Read(indices[j]));
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat d, ReadDepthPng(layout.DepthPng(j)));
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat u, ReadUnitPng(layout.UncertaintyPng(j)));
    const cv::Mat panel = SideBySide({f.image, ColorizeDepth(d), ColorizeScalar(u, 0.0, 1.0)}, o.height);
    if (!sink) {
      MOVEDEPTH_ASSIGN_OR_RETURN(sink, FrameSink::Open(o, out, in.fps, panel.size()));
    }
    MOVEDEPTH_RETURN_IF_ERROR(sink->Write(j - o.first, panel));
    progress.Update(j - o.first + 1);
  }
  progress.Finish();
  return sink->Close();
}

}  // namespace

Status RunRender(const RenderOptions& o) {
  if (o.dir.empty()) return InvalidArgument("render needs an output folder of `movedepth reconstruct`");
  if (o.video != "map" && o.video != "depth") return InvalidArgument("--video: '" + o.video + "' is not one of map, depth");
  if (o.format != "mp4" && o.format != "png") return InvalidArgument("--format: '" + o.format + "' is not one of mp4, png");
  MapVideoOptions mv;
  MOVEDEPTH_ASSIGN_OR_RETURN(mv.camera, ParseMapCamera(o.camera));
  mv.width = o.width;
  mv.height = o.height;
  mv.point_size = o.point_size;
  if (o.max_points < 1) return InvalidArgument("--max-points must be >= 1");
  mv.max_points = static_cast<size_t>(o.max_points);
  MOVEDEPTH_ASSIGN_OR_RETURN(mv.color, ParseMapColor(o.color));
  mv.first = o.first;
  mv.last = o.last;
  MOVEDEPTH_RETURN_IF_ERROR(ValidateMapVideoOptions(mv));
  const ReconstructLayout layout(o.dir);
  MOVEDEPTH_ASSIGN_OR_RETURN(SummaryInput summary, ReadSummaryInput(layout));
  const double fps = summary.fps;
  std::string out = o.out;
  if (out.empty()) {
    const std::string stem = layout.VideosDir() + "/" + (o.video == "depth" ? std::string("depth_h") + std::to_string(o.height)
                                                                      : "map_" + o.camera + "_" + o.color);
    out = o.format == "png" ? stem : stem + ".mp4";
  } else if (o.format == "mp4" && LowercaseExtension(out) != ".mp4") {
    return InvalidArgument("--out " + out + ": the video is written as H.264 MP4, so the name must end in .mp4");
  }
  if (o.video == "depth") return RenderDepthVideo(o, layout, summary, out);

  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Pose3> poses, ReadKittiTrajectory(layout.TrajectoryKitti()));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> map, ReadPly(layout.MapPly()));
  const int frames = MapVideoFrameCount(mv, static_cast<int>(poses.size()));
  if (frames == 0) {
    return InvalidArgument("--first " + std::to_string(o.first) + " is past the trajectory's last frame " +
                           std::to_string(poses.size() - 1));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSink> sink, FrameSink::Open(o, out, fps, cv::Size(mv.width & ~1, mv.height & ~1)));
  Progress progress("render map", frames);
  progress.set_enabled(o.progress);
  MOVEDEPTH_RETURN_IF_ERROR(RenderMapVideo(map, poses, mv, [&](int f, const cv::Mat& img) {
    progress.Update(f + 1);
    return sink->Write(f, img);
  }));
  progress.Finish();
  return sink->Close();
}

}  // namespace movedepth
