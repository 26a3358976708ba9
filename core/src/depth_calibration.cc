#include "movedepth/core/depth_calibration.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/ximgproc.hpp>

namespace movedepth {
namespace {

struct LogSample {
  double x, r, w;  // log predicted, log(reference / predicted), weight
};

// The weighted median of the values of (value, weight) pairs.
double WeightedMedian(std::vector<std::pair<double, double>> rw) {
  std::sort(rw.begin(), rw.end());
  double total = 0;
  for (const auto& p : rw) total += p.second;
  double acc = 0;
  for (const auto& p : rw) {
    acc += p.second;
    if (acc >= 0.5 * total) return p.first;
  }
  return rw.empty() ? 0.0 : rw.back().first;
}

}  // namespace

Status DepthCalibrationOptions::Validate(const std::string& ctx) const {
  if (min_points < 1) return InvalidArgument(ctx + ".min_points must be >= 1");
  if (points_per_bin < 1) return InvalidArgument(ctx + ".points_per_bin must be >= 1");
  if (max_bins < 1) return InvalidArgument(ctx + ".max_bins must be >= 1");
  if (!(max_correction > 0 && max_correction <= 2))
    return InvalidArgument(ctx + ".max_correction must be in (0, 2]");
  if (!(local_lambda >= 0 && local_lambda <= 1e6))
    return InvalidArgument(ctx + ".local_lambda must be in [0, 1e6] (0 = off)");
  if (!(local_dead_zone >= 0 && local_dead_zone < max_correction))
    return InvalidArgument(ctx + ".local_dead_zone must be in [0, max_correction)");
  if (!(local_sigma_color > 0 && local_sigma_color <= 255))
    return InvalidArgument(ctx + ".local_sigma_color must be in (0, 255]");
  if (enabled && !curve && local_lambda <= 0)
    return InvalidArgument(ctx + ".curve: false needs local_lambda > 0 (else nothing is done)");
  return Status::Ok();
}

namespace {

// The knots in log space, computed once for the many depths one call corrects.
struct LogCurve {
  std::vector<double> x, c;  // log knot depth, log factor

  explicit LogCurve(const DepthCalibration& cal) {
    for (size_t i = 0; i < cal.knot_depth_m.size(); ++i) {
      x.push_back(std::log(cal.knot_depth_m[i]));
      c.push_back(std::log(cal.knot_factor[i]));
    }
  }
  double Apply(double d) const {
    if (x.empty() || !(d > 0) || !std::isfinite(d)) return d;
    const double lx = std::log(d);
    const size_t n = x.size();
    double f;
    if (n == 1 || lx <= x[0]) {
      f = c[0];
    } else if (lx >= x[n - 1]) {
      f = c[n - 1];
    } else {
      size_t i = 1;
      while (x[i] < lx) ++i;
      const double t = (lx - x[i - 1]) / (x[i] - x[i - 1]);
      f = (1 - t) * c[i - 1] + t * c[i];
    }
    return d * std::exp(f);
  }
};

}  // namespace

double DepthCalibration::Apply(double d) const { return LogCurve(*this).Apply(d); }

void DepthCalibration::ApplyInPlace(cv::Mat& depth_m) const {
  if (identity()) return;
  CV_Assert(depth_m.type() == CV_32F);
  const LogCurve curve(*this);
  for (int r = 0; r < depth_m.rows; ++r) {
    float* p = depth_m.ptr<float>(r);
    for (int c = 0; c < depth_m.cols; ++c) p[c] = static_cast<float>(curve.Apply(p[c]));
  }
}

DepthCalibration FitDepthCalibration(const std::vector<DepthCalibrationSample>& samples,
                                     const DepthCalibrationOptions& o) {
  DepthCalibration cal;
  std::vector<LogSample> s;
  s.reserve(samples.size());
  for (const DepthCalibrationSample& p : samples) {
    if (!(p.predicted_m > 0) || !(p.reference_m > 0) || !(p.weight > 0) ||
        !std::isfinite(p.predicted_m) || !std::isfinite(p.reference_m) ||
        !std::isfinite(p.weight)) {
      continue;
    }
    s.push_back({std::log(static_cast<double>(p.predicted_m)),
                 std::log(static_cast<double>(p.reference_m) / p.predicted_m), p.weight});
  }
  cal.points = static_cast<int>(s.size());
  // The median ratio even with too few points for a curve (the local correction's scale).
  std::vector<std::pair<double, double>> all;
  all.reserve(s.size());
  for (const LogSample& p : s) all.emplace_back(p.r, p.w);
  const double median_r = s.empty() ? 0.0 : WeightedMedian(all);
  cal.median_factor = std::exp(median_r);
  if (cal.points < o.min_points) {
    cal.note = std::to_string(cal.points) +
               " usable points, fewer than depth_calibration.min_points (" +
               std::to_string(o.min_points) + "): no curve";
    return cal;
  }
  std::sort(s.begin(), s.end(), [](const LogSample& a, const LogSample& b) { return a.x < b.x; });
  const int bins = std::max(1, std::min(o.max_bins, cal.points / o.points_per_bin));
  std::vector<double> kx, kr;
  for (int b = 0; b < bins; ++b) {
    const size_t lo = s.size() * b / bins, hi = s.size() * (b + 1) / bins;
    std::vector<std::pair<double, double>> rw, xw;
    for (size_t i = lo; i < hi; ++i) {
      rw.emplace_back(s[i].r, s[i].w);
      xw.emplace_back(s[i].x, s[i].w);
    }
    const double x = WeightedMedian(xw);
    if (!kx.empty() && x <= kx.back() + 1e-6) continue;  // ties in the predicted depth: one knot
    kx.push_back(x);
    kr.push_back(WeightedMedian(rw));
    cal.knot_points.push_back(static_cast<int>(hi - lo));
  }
  for (size_t i = 0; i < kr.size(); ++i) {
    if (o.keep_scale) kr[i] -= median_r;
    kr[i] = std::clamp(kr[i], -o.max_correction, o.max_correction);
    // The corrected depth keeps the order of the predicted one: log d + c(log d) increases.
    if (i > 0) kr[i] = std::max(kr[i], kr[i - 1] - 0.9 * (kx[i] - kx[i - 1]));
  }
  for (size_t i = 0; i < kx.size(); ++i) {
    cal.knot_depth_m.push_back(std::exp(kx[i]));
    cal.knot_factor.push_back(std::exp(kr[i]));
  }
  return cal;
}

void AppendDepthCalibrationSamples(const cv::Mat& depth_m,
                                   const std::vector<SparseDepthPoint>& points,
                                   std::vector<DepthCalibrationSample>* samples) {
  CV_Assert(depth_m.type() == CV_32F);
  for (const SparseDepthPoint& q : points) {
    const int u = static_cast<int>(std::lround(q.u)), v = static_cast<int>(std::lround(q.v));
    if (u < 0 || v < 0 || u >= depth_m.cols || v >= depth_m.rows) continue;
    const float d = depth_m.at<float>(v, u);
    if (!(d > 0) || !std::isfinite(d)) continue;
    samples->push_back({d, q.depth_m, q.weight});
  }
}

namespace {

double LocalCorrectionUnitPeak(const DepthCalibrationOptions& o) {
  // On a flat guide the smoother's passes along rows and columns are the same 1-D solve, so a
  // point's 2-D response is the outer product of its 1-D one: its peak is the 1-D peak squared.
  // The row reaches 8 decay lengths (sqrt(lambda)) each side, so no border cuts the spread.
  const int half =
      static_cast<int>(std::min(1.0e5, std::ceil(8.0 * std::sqrt(o.local_lambda)))) + 1;
  cv::Mat flat(1, 2 * half + 1, CV_8UC3, cv::Scalar(128, 128, 128));
  cv::Mat impulse = cv::Mat::zeros(flat.size(), CV_32F), peak;
  impulse.at<float>(0, half) = 1.0f;
  cv::ximgproc::fastGlobalSmootherFilter(flat, impulse, peak, o.local_lambda, o.local_sigma_color);
  const double p = peak.at<float>(0, half);
  return std::max(1e-30, p * p);
}

}  // namespace

LocalCorrectionStats ApplyLocalCorrection(const cv::Mat& image,
                                          const std::vector<SparseDepthPoint>& points, double scale,
                                          const DepthCalibrationOptions& o, cv::Mat* depth_m) {
  CV_Assert(depth_m && depth_m->type() == CV_32F && image.type() == CV_8UC3 &&
            image.size() == depth_m->size());
  LocalCorrectionStats st;
  if (!(o.local_lambda > 0) || points.empty()) return st;
  cv::Mat& d = *depth_m;
  const double log_scale = std::log(scale > 0 && std::isfinite(scale) ? scale : 1.0);
  // The usable points: finite, inside the image, on a pixel with depth.
  struct Used {
    int u, v;
    double r, w;
  };
  std::vector<Used> used;
  double wsum = 0;
  for (const SparseDepthPoint& q : points) {
    if (!std::isfinite(q.u) || !std::isfinite(q.v) || !std::isfinite(q.depth_m) ||
        !std::isfinite(q.weight) || !(q.weight > 0) || !(q.depth_m > 0))
      continue;
    const int u = static_cast<int>(std::lround(q.u)), v = static_cast<int>(std::lround(q.v));
    if (u < 0 || v < 0 || u >= d.cols || v >= d.rows) continue;
    const float di = d.at<float>(v, u);
    if (!(di > 0) || !std::isfinite(di)) continue;
    const double r0 =
        std::clamp(std::log(q.depth_m / di) - log_scale, -o.max_correction, o.max_correction);
    // Within the dead zone the point agrees with the depth: it holds the pixels around it.
    const double r =
        r0 > 0 ? std::max(0.0, r0 - o.local_dead_zone) : std::min(0.0, r0 + o.local_dead_zone);
    used.push_back({u, v, r, q.weight});
    wsum += q.weight;
  }
  if (used.empty()) return st;
  const double wmean = wsum / used.size();            // weights in units of the mean used weight
  cv::Mat acc(d.size(), CV_32FC2, cv::Scalar(0, 0));  // (weight x log ratio, weight)
  for (const Used& p : used) {
    cv::Vec2f& a = acc.at<cv::Vec2f>(p.v, p.u);
    a[0] += static_cast<float>(p.w / wmean * p.r);
    a[1] += static_cast<float>(p.w / wmean);
  }
  st.points = static_cast<int>(used.size());
  cv::Mat spread;
  cv::ximgproc::fastGlobalSmootherFilter(image, acc, spread, o.local_lambda, o.local_sigma_color);
  const double one = LocalCorrectionUnitPeak(o);  // the spread weight that counts as one point
  double sum_abs = 0;
  int64_t n = 0, changed = 0;
  for (int y = 0; y < d.rows; ++y) {
    float* row = d.ptr<float>(y);
    const cv::Vec2f* s = spread.ptr<cv::Vec2f>(y);
    for (int x = 0; x < d.cols; ++x) {
      if (!(row[x] > 0) || !std::isfinite(row[x])) continue;
      ++n;
      const double w = s[x][1];
      if (!(w > 1e-9 * one) || !std::isfinite(w) || !std::isfinite(s[x][0])) continue;
      const double c = 1.0 - std::exp(-w / one);
      const double lr =
          std::clamp(static_cast<double>(s[x][0]) / w, -o.max_correction, o.max_correction) * c;
      row[x] = static_cast<float>(row[x] * std::exp(lr));
      sum_abs += std::abs(lr);
      changed += std::abs(lr) > std::log(1.05);
    }
  }
  st.mean_abs_log = n ? sum_abs / n : 0;
  st.changed_share = n ? static_cast<double>(changed) / n : 0;
  return st;
}

}  // namespace movedepth
