#include "movedepth/core/depth_metrics.h"

#include <algorithm>
#include <cmath>

namespace movedepth {

cv::Mat EvalMask(const cv::Mat& gt, double min_depth, double max_depth, bool garg, const cv::Mat& extra) {
  CV_Assert(gt.type() == CV_32F);
  cv::Mat mask = (gt > min_depth) & (gt < max_depth);
  if (garg) {
    const int h = gt.rows, w = gt.cols;
    const int r0 = static_cast<int>(0.40810811 * h), r1 = static_cast<int>(0.99189189 * h);
    const int c0 = static_cast<int>(0.03594771 * w), c1 = static_cast<int>(0.96405229 * w);
    cv::Mat crop(gt.size(), CV_8U, cv::Scalar(0));
    crop(cv::Range(r0, r1), cv::Range(c0, c1)).setTo(255);
    mask &= crop;
  }
  if (!extra.empty()) mask &= extra;
  return mask;
}

DepthMetrics ImageDepthMetrics(const cv::Mat& gt, const cv::Mat& pred, const cv::Mat& mask, bool median_scaling,
                               double min_depth, double max_depth, double* ratio) {
  std::vector<double> g, p;
  for (int r = 0; r < gt.rows; ++r) {
    const uchar* m = mask.ptr<uchar>(r);
    for (int c = 0; c < gt.cols; ++c) {
      if (!m[c]) continue;
      g.push_back(gt.at<float>(r, c));
      p.push_back(pred.at<float>(r, c));
    }
  }
  DepthMetrics out;
  if (g.empty()) return out;
  auto median = [](std::vector<double> v) {
    const size_t k = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + k, v.end());
    if (v.size() % 2) return v[k];
    const double hi = v[k];
    std::nth_element(v.begin(), v.begin() + k - 1, v.end());
    return 0.5 * (hi + v[k - 1]);
  };
  double s = 1.0;
  if (median_scaling) s = median(g) / median(p);
  if (ratio) *ratio = s;
  double sq_log = 0, sq = 0;
  for (size_t i = 0; i < g.size(); ++i) {
    const double pi = std::clamp(p[i] * s, min_depth, max_depth), gi = g[i];
    const double th = std::max(gi / pi, pi / gi);
    out.a1 += th < 1.25;
    out.a2 += th < 1.25 * 1.25;
    out.a3 += th < 1.25 * 1.25 * 1.25;
    out.abs_rel += std::abs(gi - pi) / gi;
    out.sq_rel += (gi - pi) * (gi - pi) / gi;
    sq += (gi - pi) * (gi - pi);
    sq_log += (std::log(gi) - std::log(pi)) * (std::log(gi) - std::log(pi));
  }
  const double n = static_cast<double>(g.size());
  out.abs_rel /= n;
  out.sq_rel /= n;
  out.rmse = std::sqrt(sq / n);
  out.rmse_log = std::sqrt(sq_log / n);
  out.a1 /= n;
  out.a2 /= n;
  out.a3 /= n;
  out.count = static_cast<int>(g.size());
  return out;
}

void DepthMetricsAccumulator::Add(const DepthMetrics& m) {
  if (m.count == 0) return;
  sum_.abs_rel += m.abs_rel;
  sum_.sq_rel += m.sq_rel;
  sum_.rmse += m.rmse;
  sum_.rmse_log += m.rmse_log;
  sum_.a1 += m.a1;
  sum_.a2 += m.a2;
  sum_.a3 += m.a3;
  ++n_;
}

DepthMetrics DepthMetricsAccumulator::Mean() const {
  DepthMetrics m;
  if (n_ == 0) return m;
  m.abs_rel = sum_.abs_rel / n_;
  m.sq_rel = sum_.sq_rel / n_;
  m.rmse = sum_.rmse / n_;
  m.rmse_log = sum_.rmse_log / n_;
  m.a1 = sum_.a1 / n_;
  m.a2 = sum_.a2 / n_;
  m.a3 = sum_.a3 / n_;
  m.count = n_;
  return m;
}

}  // namespace movedepth
