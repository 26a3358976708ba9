#include "movedepth/mapping/flow_depth.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <unordered_map>

namespace movedepth {
namespace {

cv::Mat Grey(const cv::Mat& m) {
  if (m.type() == CV_8UC1) return m;
  cv::Mat g;
  cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  return g;
}

// Bilinear sample of a CV_32FC2 field; false outside the field.
bool Sample(const cv::Mat& f, double x, double y, cv::Vec2f* out) {
  if (!(x >= 0) || !(y >= 0) || x > f.cols - 1 || y > f.rows - 1) return false;
  const int x0 = std::min(static_cast<int>(x), std::max(f.cols - 2, 0));
  const int y0 = std::min(static_cast<int>(y), std::max(f.rows - 2, 0));
  const int x1 = std::min(x0 + 1, f.cols - 1), y1 = std::min(y0 + 1, f.rows - 1);
  const float ax = static_cast<float>(x - x0), ay = static_cast<float>(y - y0);
  const cv::Vec2f a = f.at<cv::Vec2f>(y0, x0), b = f.at<cv::Vec2f>(y0, x1);
  const cv::Vec2f c = f.at<cv::Vec2f>(y1, x0), d = f.at<cv::Vec2f>(y1, x1);
  *out = (a * (1 - ax) + b * ax) * (1 - ay) + (c * (1 - ax) + d * ax) * ay;
  return true;
}

}  // namespace

Status FlowDepthOptions::Validate(const std::string& context) const {
  const std::string p = context + ".flow_";
  if (gap < 1) return InvalidArgument(p + "gap must be >= 1, got " + std::to_string(gap));
  if (max_gap < gap || max_gap > 1000) {
    return InvalidArgument(p + "max_gap must be in flow_gap (" + std::to_string(gap) +
                           ") .. 1000, got " + std::to_string(max_gap));
  }
  if (step_px < 1)
    return InvalidArgument(p + "step_px must be >= 1, got " + std::to_string(step_px));
  if (!(min_parallax_px > 0) || !std::isfinite(min_parallax_px)) {
    return InvalidArgument(p + "min_parallax_px must be > 0");
  }
  if (!(max_epipolar_px > 0) || !std::isfinite(max_epipolar_px)) {
    return InvalidArgument(p + "max_epipolar_px must be > 0");
  }
  if (!(max_forward_backward_px > 0) || !std::isfinite(max_forward_backward_px)) {
    return InvalidArgument(p + "max_forward_backward_px must be > 0");
  }
  if (!(min_gradient >= 0) || !std::isfinite(min_gradient)) {
    return InvalidArgument(p + "min_gradient must be >= 0");
  }
  if (!(max_disagreement > 0) || !std::isfinite(max_disagreement)) {
    return InvalidArgument(p + "max_disagreement must be > 0");
  }
  if (!(max_log_ratio_to_depth > 0) || !std::isfinite(max_log_ratio_to_depth)) {
    return InvalidArgument(p + "max_log_ratio_to_depth must be > 0 and finite");
  }
  if (!(min_depth_m > 0) || !(max_depth_m > min_depth_m) || !std::isfinite(max_depth_m)) {
    return InvalidArgument(p + "min_depth_m and flow_max_depth_m must satisfy 0 < min < max");
  }
  return Status::Ok();
}

Result<FlowPair> ComputeFlowPair(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty() || a.size() != b.size() || a.type() != b.type() ||
      (a.type() != CV_8UC3 && a.type() != CV_8UC1)) {
    return InvalidArgument("flow: the two images must be 8-bit BGR or grey of the same size");
  }
  const cv::Mat ga = Grey(a), gb = Grey(b);
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  FlowPair f;
  dis->calc(ga, gb, f.a_to_b);
  dis->calc(gb, ga, f.b_to_a);
  return f;
}

Result<std::vector<SparseDepthPoint>> FlowDepthPoints(
    const cv::Mat& ref, const cv::Mat& ref_to_src, const cv::Mat& src_to_ref, const Intrinsics& k,
    const Pose3& src_from_ref, const FlowDepthOptions& o, FlowDepthStats* stats) {
  MOVEDEPTH_RETURN_IF_ERROR(o.Validate());
  const cv::Size size(k.width, k.height);
  if (ref.size() != size || ref_to_src.size() != size || src_to_ref.size() != size ||
      ref_to_src.type() != CV_32FC2 || src_to_ref.type() != CV_32FC2 ||
      (ref.type() != CV_8UC3 && ref.type() != CV_8UC1)) {
    return InvalidArgument("flow depth: the image and both flows (CV_32FC2) must be " +
                           std::to_string(k.width) + "x" + std::to_string(k.height) +
                           " (the intrinsics' size)");
  }
  std::vector<SparseDepthPoint> out;
  FlowDepthStats st;
  const Eigen::Matrix3d R = src_from_ref.linear();
  const Eigen::Vector3d t = src_from_ref.translation();
  if (!R.allFinite() || !t.allFinite() || t.norm() < 1e-9) {
    if (stats) *stats = st;
    return out;
  }
  Eigen::Matrix3d K;
  K << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1;
  const Eigen::Matrix3d KR = K * R;
  const Eigen::Vector3d B = K * t;
  const cv::Mat grey = Grey(ref);
  cv::Mat gx, gy;
  cv::Sobel(grey, gx, CV_32F, 1, 0, 3, 1.0 / 8);
  cv::Sobel(grey, gy, CV_32F, 0, 1, 3, 1.0 / 8);
  const double half = o.step_px / 2.0;
  for (int v = static_cast<int>(half); v < k.height; v += o.step_px) {
    for (int u = static_cast<int>(half); u < k.width; u += o.step_px) {
      ++st.candidates;
      const float g = std::hypot(gx.at<float>(v, u), gy.at<float>(v, u));
      if (g < o.min_gradient) continue;
      const cv::Vec2f f = ref_to_src.at<cv::Vec2f>(v, u);
      if (!std::isfinite(f[0]) || !std::isfinite(f[1])) continue;
      const double us = u + f[0], vs = v + f[1];
      cv::Vec2f back;
      if (!Sample(src_to_ref, us, vs, &back)) continue;
      if (std::hypot(f[0] + back[0], f[1] + back[1]) > o.max_forward_backward_px) continue;
      const Eigen::Vector3d x((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const Eigen::Vector3d A = KR * x;
      if (!(A.z() > 1e-9)) continue;  // the ray's far end behind the source camera
      const double c1 = us * A.z() - A.x(), e1 = B.x() - us * B.z();
      const double c2 = vs * A.z() - A.y(), e2 = B.y() - vs * B.z();
      const double cc = c1 * c1 + c2 * c2;
      if (!(cc > 1e-12)) continue;
      const double d = (c1 * e1 + c2 * e2) / cc;
      if (!(d >= o.min_depth_m) || !(d <= o.max_depth_m)) continue;
      const Eigen::Vector3d P = A * d + B;
      if (!(P.z() > 1e-9)) continue;
      const double pu = P.x() / P.z(), pv = P.y() / P.z();
      if (std::hypot(pu - us, pv - vs) > o.max_epipolar_px) continue;
      const double parallax = std::hypot(pu - A.x() / A.z(), pv - A.y() / A.z());
      if (parallax < o.min_parallax_px) continue;
      SparseDepthPoint q;
      q.u = static_cast<float>(u);
      q.v = static_cast<float>(v);
      q.depth_m = static_cast<float>(d);
      q.weight = static_cast<float>(std::min(parallax / o.min_parallax_px, 4.0));
      out.push_back(q);
    }
  }
  st.kept = static_cast<int>(out.size());
  if (stats) *stats = st;
  return out;
}

std::vector<SparseDepthPoint> AgreeingFlowPoints(const std::vector<SparseDepthPoint>& a,
                                                 const std::vector<SparseDepthPoint>& b,
                                                 const FlowDepthOptions& o) {
  // Pixels as (v, u), both within 0 .. 2^31; points off that range or not finite have no partner.
  auto valid = [](const SparseDepthPoint& p) {
    return std::isfinite(p.u) && std::isfinite(p.v) && p.u >= 0 && p.v >= 0 && p.u < 2e9f &&
           p.v < 2e9f;
  };
  auto key = [](const SparseDepthPoint& p) {
    return (static_cast<uint64_t>(std::lround(p.v)) << 32) |
           static_cast<uint32_t>(std::lround(p.u));
  };
  std::unordered_map<uint64_t, const SparseDepthPoint*> in_b;
  in_b.reserve(b.size());
  for (const SparseDepthPoint& p : b) {
    if (valid(p)) in_b.emplace(key(p), &p);
  }
  std::vector<SparseDepthPoint> out;
  for (const SparseDepthPoint& p : a) {
    if (!valid(p)) continue;
    const auto it = in_b.find(key(p));
    if (it == in_b.end() || !(p.depth_m > 0) || !(it->second->depth_m > 0)) continue;
    const double lr = std::log(static_cast<double>(p.depth_m) / it->second->depth_m);
    if (!(std::abs(lr) <= o.max_disagreement)) continue;
    SparseDepthPoint q = p;
    q.depth_m = static_cast<float>(std::sqrt(static_cast<double>(p.depth_m) * it->second->depth_m));
    q.weight = 0.5f * (p.weight + it->second->weight);
    out.push_back(q);
  }
  return out;
}

}  // namespace movedepth
