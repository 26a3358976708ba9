#include "movedepth/core/camera.h"

#include <cstdio>

#include <cmath>
#include <sstream>

namespace movedepth {

Status Intrinsics::Validate() const {
  if (!(std::isfinite(fx) && fx > 0 && std::isfinite(fy) && fy > 0)) {
    return InvalidArgument("focal lengths must be positive and finite (fx=" + std::to_string(fx) +
                           ", fy=" + std::to_string(fy) + ")");
  }
  if (!(std::isfinite(cx) && std::isfinite(cy))) return InvalidArgument("principal point is not finite");
  if (width <= 0 || height <= 0) {
    return InvalidArgument("image size must be positive (" + std::to_string(width) + "x" +
                           std::to_string(height) + ")");
  }
  return Status::Ok();
}

Status Intrinsics::ValidatePlausible() const {
  MOVEDEPTH_RETURN_IF_ERROR(Validate());
  auto fov_deg = [](double f, int size) { return 2.0 * std::atan(size / (2.0 * f)) * 180.0 / M_PI; };
  const double hfov = fov_deg(fx, width), vfov = fov_deg(fy, height);
  if (hfov < 10 || hfov > 170 || vfov < 5 || vfov > 170) {
    char b[256];
    std::snprintf(b, sizeof(b),
                  "implausible intrinsics for a %dx%d image: fx=%g, fy=%g give a field of view of %.1f x %.1f deg "
                  "(normalised or for another resolution? fx, fy, cx, cy are pixels of the frames as stored)",
                  width, height, fx, fy, hfov, vfov);
    return InvalidArgument(b);
  }
  if (cx < -0.5 || cx > width - 0.5 || cy < -0.5 || cy > height - 0.5) {
    return InvalidArgument("implausible intrinsics: principal point (" + std::to_string(cx) + ", " + std::to_string(cy) +
                           ") lies outside the " + std::to_string(width) + "x" + std::to_string(height) + " image");
  }
  return Status::Ok();
}

Intrinsics Intrinsics::Resized(int new_width, int new_height) const {
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  Intrinsics out = *this;
  out.fx = fx * sx;
  out.fy = fy * sy;
  out.cx = (cx + 0.5) * sx - 0.5;
  out.cy = (cy + 0.5) * sy - 0.5;
  out.width = new_width;
  out.height = new_height;
  return out;
}

Intrinsics Intrinsics::Cropped(int x0, int y0, int new_width, int new_height) const {
  Intrinsics out = *this;
  out.cx = cx - x0;
  out.cy = cy - y0;
  out.width = new_width;
  out.height = new_height;
  return out;
}

Eigen::Matrix3d Intrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d Intrinsics::Project(const Eigen::Vector3d& x) const {
  return {fx * x.x() / x.z() + cx, fy * x.y() / x.z() + cy};
}

Eigen::Vector3d Intrinsics::Unproject(double u, double v, double z) const {
  return {(u - cx) / fx * z, (v - cy) / fy * z, z};
}

Intrinsics Intrinsics::FromK(const Eigen::Matrix3d& k, int width, int height) {
  Intrinsics out;
  out.fx = k(0, 0);
  out.fy = k(1, 1);
  out.cx = k(0, 2);
  out.cy = k(1, 2);
  out.width = width;
  out.height = height;
  return out;
}

std::string Intrinsics::ToString() const {
  std::ostringstream s;
  s.precision(10);
  s << "fx=" << fx << " fy=" << fy << " cx=" << cx << " cy=" << cy << " size=" << width << "x"
    << height;
  return s.str();
}

Intrinsics ResizedIntrinsics(const Intrinsics& k, int w, int h, IntrinsicsRule rule) {
  if (rule == IntrinsicsRule::kPixelCentre) return k.Resized(w, h);
  return Intrinsics{k.fx / k.width * w, k.fy / k.height * h, k.cx / k.width * w, k.cy / k.height * h, w, h};
}

Intrinsics FlippedIntrinsics(const Intrinsics& k, IntrinsicsRule rule) {
  Intrinsics f = k;
  f.cx = (rule == IntrinsicsRule::kLegacyScaling ? k.width : k.width - 1) - k.cx;
  return f;
}

}  // namespace movedepth
