// Pinhole camera intrinsics.
//
// Pixel convention (OpenCV, KITTI): integer pixel coordinates (u, v) are pixel *centres*; the image
// spans the continuous range [-0.5, width - 0.5) x [-0.5, height - 0.5). A point x_cam (metres, camera
// frame: x right, y down, z forward) projects to u = fx * x / z + cx, v = fy * y / z + cy.
//
// Under a resize by s = new_size / old_size the continuous coordinate maps as u' = (u + 0.5) s - 0.5,
// so fx' = s fx and cx' = s (cx + 0.5) - 0.5. This is what cv::resize (INTER_LINEAR/AREA) and
// grid_sample(align_corners=false) do. Crops shift the principal point by the crop origin.
#pragma once

#include <Eigen/Core>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

struct Intrinsics {
  double fx = 0.0;  // focal length, pixels
  double fy = 0.0;
  double cx = 0.0;  // principal point, pixels (pixel-centre convention above)
  double cy = 0.0;
  int width = 0;    // image size, pixels
  int height = 0;

  // Fails when the focal lengths are not positive/finite or the size is not positive.
  Status Validate() const;
  // Validate, and a pinhole camera a driving video can come from: a horizontal field of view
  // between 10 and 170 degrees (fx in [0.044, 5.7] x width, likewise fy) and the principal point
  // inside the image. Catches normalised intrinsics (fx = 0.58 for a 640-pixel image) and
  // intrinsics of another resolution.
  Status ValidatePlausible() const;

  // Intrinsics of the same camera after resizing the image to new_width x new_height.
  Intrinsics Resized(int new_width, int new_height) const;

  // Intrinsics of the window [x0, x0 + new_width) x [y0, y0 + new_height) cut from the image.
  Intrinsics Cropped(int x0, int y0, int new_width, int new_height) const;

  // 3x3 calibration matrix K.
  Eigen::Matrix3d K() const;

  // Projects a camera-frame point (z > 0 expected) to continuous pixel coordinates.
  Eigen::Vector2d Project(const Eigen::Vector3d& x_in_cam) const;
  // Back-projects pixel (u, v) at depth z (camera z, metres or network units) to the camera frame.
  Eigen::Vector3d Unproject(double u, double v, double z) const;

  // Builds intrinsics from a 3x3 (or the left 3x3 of a 3x4 projection) matrix.
  static Intrinsics FromK(const Eigen::Matrix3d& K, int width, int height);

  std::string ToString() const;
};

// How intrinsics follow an image resize. kPixelCentre is the exact rule above (cv::resize);
// kLegacyScaling is the authors' release: every entry scaled by the size ratio, no half-pixel
// shift (fx' = fx W'/W, cx' = cx W'/W), the convention their weights were trained with.
enum class IntrinsicsRule { kPixelCentre, kLegacyScaling };

// `k` for the image resized to new_width x new_height under `rule`.
Intrinsics ResizedIntrinsics(const Intrinsics& k, int new_width, int new_height, IntrinsicsRule rule);
// `k` for the image mirrored left-right: cx' = width - 1 - cx (pixel centres) or width - cx (legacy).
Intrinsics FlippedIntrinsics(const Intrinsics& k, IntrinsicsRule rule);

}  // namespace movedepth
