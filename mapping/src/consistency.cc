#include "movedepth/mapping/consistency.h"

#include <cmath>
#include <numeric>
#include <string>

#include "movedepth/core/parallel.h"

namespace movedepth {
namespace {

constexpr float kMinDepth = 1e-3f;

bool FinitePose(const Pose3& p) { return p.matrix().allFinite(); }

}  // namespace

Status ValidateConsistencyOptions(const ConsistencyOptions& o) {
  if (o.window < 0) return InvalidArgument("mapping.consistency_window must be >= 0, got " + std::to_string(o.window));
  if (o.min_views < 1) {
    return InvalidArgument("mapping.consistency_min_views must be >= 1, got " + std::to_string(o.min_views));
  }
  if (o.window > 0 && o.min_views > 2 * o.window) {
    return InvalidArgument("mapping.consistency_min_views (" + std::to_string(o.min_views) +
                           ") exceeds the 2 x consistency_window neighbours a frame has");
  }
  if (!(o.max_reprojection_px > 0)) return InvalidArgument("mapping.consistency_reprojection_px must be > 0");
  if (!(o.max_relative_depth_error > 0)) return InvalidArgument("mapping.consistency_depth_error must be > 0");
  if (o.pixel_stride < 1) return InvalidArgument("consistency pixel stride must be >= 1");
  return Status::Ok();
}

Result<cv::Mat> GeometricConsistencyMask(const cv::Mat& ref, const Pose3& world_from_ref,
                                         const std::vector<DepthView>& neighbours, const Intrinsics& k,
                                         const ConsistencyOptions& o, ConsistencyCounts* counts) {
  MOVEDEPTH_RETURN_IF_ERROR(ValidateConsistencyOptions(o));
  if (ref.type() != CV_32F || ref.cols != k.width || ref.rows != k.height) {
    return InvalidArgument("consistency: the reference depth must be CV_32F " + std::to_string(k.width) + "x" +
                           std::to_string(k.height) + " (the intrinsics' size)");
  }
  if (!FinitePose(world_from_ref)) return InvalidArgument("consistency: non-finite reference pose");
  struct Nb {
    const cv::Mat* depth;
    Eigen::Matrix3d r_nb_from_ref, r_ref_from_nb;
    Eigen::Vector3d t_nb_from_ref, t_ref_from_nb;
  };
  std::vector<Nb> nbs;
  for (size_t i = 0; i < neighbours.size(); ++i) {
    const DepthView& v = neighbours[i];
    if (v.depth_m == nullptr || v.depth_m->type() != CV_32F || v.depth_m->size() != ref.size()) {
      return InvalidArgument("consistency: neighbour " + std::to_string(i) +
                             "'s depth is not CV_32F of the reference's size");
    }
    if (!FinitePose(v.world_from_cam)) {
      return InvalidArgument("consistency: neighbour " + std::to_string(i) + " has a non-finite pose");
    }
    const Pose3 nb_from_ref = v.world_from_cam.inverse() * world_from_ref;
    const Pose3 ref_from_nb = nb_from_ref.inverse();
    nbs.push_back({v.depth_m, nb_from_ref.linear(), ref_from_nb.linear(), nb_from_ref.translation(),
                   ref_from_nb.translation()});
  }
  cv::Mat mask(ref.size(), CV_8U, cv::Scalar(0));
  const bool enough_views = static_cast<int>(nbs.size()) >= o.min_views;
  const double max_px2 = o.max_reprojection_px * o.max_reprojection_px;
  const int w = ref.cols, h = ref.rows, s = o.pixel_stride;
  const size_t rows = static_cast<size_t>((h + s - 1) / s);
  std::vector<size_t> row_checked(rows, 0), row_kept(rows, 0);
  // Does neighbour `nb` reproduce the reference point p_ref seen at pixel (x, y)?
  auto agrees = [&](const Nb& nb, const Eigen::Vector3d& p_ref, int x, int y) {
    const Eigen::Vector3d p_nb = nb.r_nb_from_ref * p_ref + nb.t_nb_from_ref;
    if (!(p_nb.z() > kMinDepth)) return false;
    const Eigen::Vector2d q = k.Project(p_nb);
    // The neighbour's depth at q, bilinear over its four pixels (all must have depth).
    const int u0 = static_cast<int>(std::floor(q.x())), v0 = static_cast<int>(std::floor(q.y()));
    if (u0 < 0 || v0 < 0 || u0 + 1 >= w || v0 + 1 >= h) return false;
    const float* r0 = nb.depth->ptr<float>(v0) + u0;
    const float* r1 = nb.depth->ptr<float>(v0 + 1) + u0;
    if (!(r0[0] > kMinDepth && r0[1] > kMinDepth && r1[0] > kMinDepth && r1[1] > kMinDepth)) return false;
    const double a = q.x() - u0, b = q.y() - v0;
    const double dn = (1 - b) * ((1 - a) * r0[0] + a * r0[1]) + b * ((1 - a) * r1[0] + a * r1[1]);
    if (!std::isfinite(dn)) return false;
    const Eigen::Vector3d q_ref = nb.r_ref_from_nb * k.Unproject(q.x(), q.y(), dn) + nb.t_ref_from_nb;
    if (!(q_ref.z() > kMinDepth)) return false;
    const Eigen::Vector2d back = k.Project(q_ref) - Eigen::Vector2d(x, y);
    return back.squaredNorm() <= max_px2 && std::abs(q_ref.z() - p_ref.z()) <= o.max_relative_depth_error * p_ref.z();
  };
  ParallelFor(rows, o.threads, [&](size_t ri) {
    const int y = static_cast<int>(ri) * s;
    const float* dr = ref.ptr<float>(y);
    uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = 0; x < w; x += s) {
      const double d = dr[x];
      if (!(d > kMinDepth) || !std::isfinite(d)) continue;
      ++row_checked[ri];
      if (!enough_views) continue;
      const Eigen::Vector3d p_ref = k.Unproject(x, y, d);
      int agree = 0;
      for (size_t n = 0; n < nbs.size() && agree < o.min_views; ++n) agree += agrees(nbs[n], p_ref, x, y);
      if (agree >= o.min_views) {
        m[x] = 255;
        ++row_kept[ri];
      }
    }
  });
  if (counts) {
    counts->checked = std::accumulate(row_checked.begin(), row_checked.end(), size_t{0});
    counts->kept = std::accumulate(row_kept.begin(), row_kept.end(), size_t{0});
  }
  return mask;
}

}  // namespace movedepth
