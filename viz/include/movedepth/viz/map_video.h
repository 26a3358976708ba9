// Rendering a fused map along a trajectory (OSMesa), shared by `reconstruct` and `render`.
//
// World frame = the trajectory's (metres; for movedepth outputs the first camera: x right, y down,
// z forward), so "up" is -y. Frames go to a sink (an MP4 writer, a PNG folder) one at a time.
#pragma once

#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"
#include "movedepth/core/map_point.h"

namespace movedepth {

enum class MapCamera { kFollow, kBirdseye, kOrbit };
enum class MapColor { kRgb, kHeight, kDepth, kUncertainty };
const char* MapCameraName(MapCamera camera);  // "follow" | "birdseye" | "orbit"
const char* MapColorName(MapColor color);     // "rgb" | "height" | "depth" | "uncertainty"
// Errors name `flag` and list the choices.
Result<MapCamera> ParseMapCamera(const std::string& name, const std::string& flag = "--camera");
Result<MapColor> ParseMapColor(const std::string& name, const std::string& flag = "--color");

struct MapVideoOptions {
  MapCamera camera = MapCamera::kFollow;  // follow (8 m behind, 4 m above) | birdseye (35 m above) | orbit
  int width = 640, height = 360;  // rounded down to even
  double point_size = 2.0;        // splat size, pixels
  MapColor color = MapColor::kRgb;  // rgb | height | depth | uncertainty (1 / fused confidence)
  int first = 0, last = -1;       // trajectory frames to follow (inclusive; -1 = the last)
  size_t max_points = 2000000;    // larger maps are thinned (every k-th point) for speed
  bool show_trajectory = true;
};

// Checks the option values; errors name the option.
Status ValidateMapVideoOptions(const MapVideoOptions& options);

// Number of frames RenderMapVideo will produce for a trajectory of `poses` poses.
int MapVideoFrameCount(const MapVideoOptions& options, int poses);

// Renders and hands each frame (CV_8UC3 BGR, width x height) with its index to `sink`, which may
// fail to stop the rendering. Fails on an empty trajectory or map.
Status RenderMapVideo(const std::vector<MapPoint>& map, const std::vector<Pose3>& world_from_cam,
                      const MapVideoOptions& options,
                      const std::function<Status(int, const cv::Mat&)>& sink);

}  // namespace movedepth
