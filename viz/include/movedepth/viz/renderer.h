// Off-screen rendering of textured meshes, point clouds and polylines through a pinhole camera,
// with per-pixel metric depth read back.
//
// Geometry is in a world frame of the caller's choosing (metres). The camera is given by
// Intrinsics (pixel centres at integer coordinates, as everywhere in this project) and
// cam_from_world (camera frame: x right, y down, z forward). The projection matches K exactly:
// a point X projects to the pixel whose centre is (fx X/Z + cx, fy Y/Z + cy), and the depth read
// back at pixel (u, v) is the camera z of the surface seen through that pixel centre, in metres,
// float32 (0 where nothing was drawn). Colour is 8-bit BGR, row 0 at the top.
//
// The only backend is OSMesa (Mesa's off-screen software OpenGL, llvmpipe): no display or GPU is
// needed. Output is deterministic: the same scene and camera give the same bytes.
// A Renderer is not thread-safe and owns its GL context.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

// A triangle mesh with texture coordinates; positions in the object frame, metres.
struct Mesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Vector2f> uvs;      // one per position; texture repeats outside [0, 1]
  std::vector<Eigen::Vector3f> normals;  // optional (empty: flat, unlit)
  std::vector<uint32_t> indices;         // 3 per triangle
};

struct RenderCamera {
  Intrinsics intrinsics;
  Pose3 cam_from_world = Pose3::Identity();
  double near_m = 0.1;   // geometry closer than this is clipped
  double far_m = 1000.0;
};

struct RenderOutput {
  cv::Mat color;    // CV_8UC3, BGR
  cv::Mat depth_m;  // CV_32F, camera z in metres, 0 = background
  cv::Mat object_id;  // CV_32S, id of the mesh seen at each pixel, -1 = background / points
};

class Renderer {
 public:
  virtual ~Renderer() = default;

  // Uploads an 8-bit BGR texture (mipmapped, repeating). Returns its id.
  virtual Result<int> AddTexture(const cv::Mat& bgr) = 0;
  // Adds a mesh drawn with texture `texture_id`; returns the mesh id (used in object_id).
  // `light` scales the texture colour (1 = as is); with normals, a fixed sun direction in the
  // world frame adds Lambertian shading that does not depend on the camera.
  virtual Result<int> AddMesh(const Mesh& mesh, int texture_id, float light = 1.0f) = 0;
  // Places mesh `mesh_id` (default: identity).
  virtual Status SetMeshPose(int mesh_id, const Pose3& world_from_object) = 0;
  virtual Status SetMeshVisible(int mesh_id, bool visible) = 0;

  // Point clouds (world frame) drawn as square splats of `size_px` pixels, colours BGR.
  virtual Result<int> AddPoints(const std::vector<Eigen::Vector3f>& points,
                                const std::vector<cv::Vec3b>& colors, float size_px) = 0;
  // A polyline (world frame) of one colour, `width_px` wide.
  virtual Result<int> AddPolyline(const std::vector<Eigen::Vector3f>& points, cv::Vec3b color,
                                  float width_px) = 0;
  // Removes everything drawn (meshes, points, polylines); textures stay.
  virtual void ClearScene() = 0;

  virtual void SetBackground(cv::Vec3b bgr) = 0;
  // Renders at the camera's intrinsics size (any size up to the backend's limit).
  virtual Result<RenderOutput> Render(const RenderCamera& camera) = 0;
};

// An OSMesa (software OpenGL 3.3 core) renderer. Fails with a message if no context can be made.
Result<std::unique_ptr<Renderer>> CreateOsmesaRenderer();

}  // namespace movedepth
