#include "movedepth/viz/map_video.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "movedepth/viz/colormap.h"
#include "movedepth/viz/renderer.h"

namespace movedepth {

const char* MapCameraName(MapCamera c) {
  switch (c) {
    case MapCamera::kFollow: return "follow";
    case MapCamera::kBirdseye: return "birdseye";
    case MapCamera::kOrbit: return "orbit";
  }
  return "?";
}

const char* MapColorName(MapColor c) {
  switch (c) {
    case MapColor::kRgb: return "rgb";
    case MapColor::kHeight: return "height";
    case MapColor::kDepth: return "depth";
    case MapColor::kUncertainty: return "uncertainty";
  }
  return "?";
}

Result<MapCamera> ParseMapCamera(const std::string& name, const std::string& flag) {
  for (MapCamera c : {MapCamera::kFollow, MapCamera::kBirdseye, MapCamera::kOrbit}) {
    if (name == MapCameraName(c)) return c;
  }
  return InvalidArgument(flag + ": '" + name + "' is not one of follow, birdseye, orbit");
}

Result<MapColor> ParseMapColor(const std::string& name, const std::string& flag) {
  for (MapColor c : {MapColor::kRgb, MapColor::kHeight, MapColor::kDepth, MapColor::kUncertainty}) {
    if (name == MapColorName(c)) return c;
  }
  return InvalidArgument(flag + ": '" + name + "' is not one of rgb, height, depth, uncertainty");
}

namespace {

const Eigen::Vector3d kDown(0, 1, 0);  // world "down" (camera y at the first frame)

// cam_from_world of a camera at `eye` looking along `forward`, image "down" as close to world down
// as the view allows (`down_hint` for straight-down views).
Pose3 LookAlong(const Eigen::Vector3d& eye, Eigen::Vector3d forward, const Eigen::Vector3d& down_hint) {
  forward.normalize();
  Eigen::Vector3d x = down_hint.cross(forward);
  if (x.norm() < 1e-6) x = Eigen::Vector3d(1, 0, 0).cross(forward);
  x.normalize();
  const Eigen::Vector3d y = forward.cross(x);
  Pose3 world_from_cam = Pose3::Identity();
  world_from_cam.linear().col(0) = x;
  world_from_cam.linear().col(1) = y;
  world_from_cam.linear().col(2) = forward;
  world_from_cam.translation() = eye;
  return world_from_cam.inverse();
}

// Heading on the ground (unit, x-z plane) around frame j, from the path 5 frames either side.
Eigen::Vector3d Heading(const std::vector<Pose3>& poses, int j) {
  const int n = static_cast<int>(poses.size());
  Eigen::Vector3d d = poses[std::min(n - 1, j + 5)].translation() - poses[std::max(0, j - 5)].translation();
  d.y() = 0;
  if (d.norm() < 0.5) {  // standing still: the camera's own forward axis
    d = poses[j].linear().col(2);
    d.y() = 0;
  }
  return d.norm() > 1e-9 ? d.normalized() : Eigen::Vector3d(0, 0, 1);
}

// Per-point colours for the scalar colourings: magma between the 2nd and 98th percentiles.
std::vector<cv::Vec3b> ScalarColors(const std::vector<float>& values) {
  std::vector<float> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const float lo = sorted[sorted.size() * 2 / 100], hi = sorted[sorted.size() * 98 / 100];
  cv::Mat row(1, static_cast<int>(values.size()), CV_32F, const_cast<float*>(values.data()));
  const cv::Mat c = ColorizeScalar(row, lo, hi > lo ? hi : lo + 1e-3f);
  return std::vector<cv::Vec3b>(c.begin<cv::Vec3b>(), c.end<cv::Vec3b>());
}

}  // namespace

Status ValidateMapVideoOptions(const MapVideoOptions& o) {
  if (o.width < 32 || o.height < 32 || o.width > 8192 || o.height > 8192) {
    return InvalidArgument("--width/--height must be 32..8192 pixels");
  }
  if (!(o.point_size > 0 && o.point_size <= 64)) return InvalidArgument("--point-size must be in (0, 64] pixels");
  if (o.first < 0) return InvalidArgument("--first must be >= 0");
  if (o.last >= 0 && o.last < o.first) return InvalidArgument("--last must be >= --first");
  return Status::Ok();
}

int MapVideoFrameCount(const MapVideoOptions& o, int poses) {
  const int last = o.last < 0 ? poses - 1 : std::min(o.last, poses - 1);
  return std::max(0, last - o.first + 1);
}

Status RenderMapVideo(const std::vector<MapPoint>& map, const std::vector<Pose3>& world_from_cam,
                      const MapVideoOptions& o, const std::function<Status(int, const cv::Mat&)>& sink) {
  MOVEDEPTH_RETURN_IF_ERROR(ValidateMapVideoOptions(o));
  if (map.empty()) return InvalidArgument("the map has no points to render");
  if (world_from_cam.empty()) return InvalidArgument("the trajectory has no poses");
  const int frames = MapVideoFrameCount(o, static_cast<int>(world_from_cam.size()));
  if (frames == 0) {
    return InvalidArgument("--first " + std::to_string(o.first) + " is past the trajectory's last frame " +
                           std::to_string(world_from_cam.size() - 1));
  }
  const size_t stride = (map.size() + o.max_points - 1) / std::max<size_t>(o.max_points, 1);
  std::vector<Eigen::Vector3f> pts;
  std::vector<cv::Vec3b> cols;
  std::vector<float> scalar;
  Eigen::Vector3f lo = map[0].position, hi = lo;
  for (size_t i = 0; i < map.size(); i += std::max<size_t>(stride, 1)) {
    const MapPoint& p = map[i];
    pts.push_back(p.position);
    cols.emplace_back(p.b, p.g, p.r);
    if (o.color == MapColor::kHeight) scalar.push_back(-p.position.y());
    if (o.color == MapColor::kUncertainty) scalar.push_back(-std::log(std::max(p.confidence, 1e-12f)));
    lo = lo.cwiseMin(p.position);
    hi = hi.cwiseMax(p.position);
  }
  if (!scalar.empty()) cols = ScalarColors(scalar);

  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<Renderer> renderer, CreateOsmesaRenderer());
  MOVEDEPTH_RETURN_IF_ERROR(renderer->AddPoints(pts, cols, static_cast<float>(o.point_size)).status());
  if (o.show_trajectory && world_from_cam.size() > 1) {
    std::vector<Eigen::Vector3f> path;
    for (const Pose3& p : world_from_cam) path.push_back(p.translation().cast<float>());
    MOVEDEPTH_RETURN_IF_ERROR(renderer->AddPolyline(path, cv::Vec3b(40, 40, 230), 3.0f).status());
  }
  renderer->SetBackground(cv::Vec3b(30, 30, 30));
  const int w = o.width & ~1, h = o.height & ~1;
  RenderCamera cam;
  cam.intrinsics = Intrinsics{0.6 * w, 0.6 * w, (w - 1) / 2.0, (h - 1) / 2.0, w, h};
  cam.far_m = 5000;
  const Eigen::Vector3d centre = (0.5f * (lo + hi)).cast<double>();
  const double extent = std::max<double>({hi.x() - lo.x(), hi.z() - lo.z(), 20.0});
  for (int f = 0; f < frames; ++f) {
    const int j = o.first + f;
    const Eigen::Vector3d p = world_from_cam[j].translation();
    if (o.camera == MapCamera::kFollow) {
      // 8 m behind and 4 m above the car, looking slightly down.
      Pose3 chase = Pose3::Identity();
      chase.linear() = Eigen::AngleAxisd(-0.35, Eigen::Vector3d::UnitX()).matrix();  // pitch down (y is down)
      chase.translation() = Eigen::Vector3d(0, -4.0, -8.0);
      cam.cam_from_world = (world_from_cam[j] * chase).inverse();
    } else if (o.camera == MapCamera::kBirdseye) {
      // Straight down from 35 m, the direction of travel pointing up in the image.
      cam.cam_from_world = LookAlong(p - 35.0 * kDown, kDown, -Heading(world_from_cam, j));
    } else {
      // Once around the map's centre, at 0.7 x its extent and 0.4 x above.
      const double a = 2.0 * M_PI * f / frames;
      const Eigen::Vector3d eye = centre + 0.7 * extent * Eigen::Vector3d(std::sin(a), 0, -std::cos(a)) -
                                  0.4 * extent * kDown;
      cam.cam_from_world = LookAlong(eye, centre - eye, kDown);
    }
    MOVEDEPTH_ASSIGN_OR_RETURN(RenderOutput img, renderer->Render(cam));
    cv::Mat frame = img.color;
    if (o.color == MapColor::kDepth) {
      // Colour by the distance from this view: the renderer's own depth read-back.
      const cv::Mat colored = ColorizeDepth(img.depth_m);
      colored.copyTo(frame, img.depth_m > 0);
    }
    MOVEDEPTH_RETURN_IF_ERROR(sink(f, frame));
  }
  return Status::Ok();
}

}  // namespace movedepth
