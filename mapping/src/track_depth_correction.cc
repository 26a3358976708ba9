// Per-frame power-law correction of the network depth by the triangulated tracks.
#include "movedepth/mapping/track_depth_correction.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace movedepth {
namespace {

struct Sample {
  double x, y, w;  // log network depth, log track depth, weight
};

// Bilinear depth at pixel (u, v) (pixel centres at integers); 0 where a neighbour has none.
double DepthAt(const cv::Mat& d, double u, double v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= d.cols || y0 + 1 >= d.rows) return 0.0;
  const double fx = u - x0, fy = v - y0;
  const float q[4] = {d.at<float>(y0, x0), d.at<float>(y0, x0 + 1), d.at<float>(y0 + 1, x0), d.at<float>(y0 + 1, x0 + 1)};
  for (float z : q) {
    if (!(z > 0) || !std::isfinite(z)) return 0.0;
  }
  return (1 - fy) * ((1 - fx) * q[0] + fx * q[1]) + fy * ((1 - fx) * q[2] + fx * q[3]);
}

double WeightedMedian(std::vector<std::pair<double, double>> vw) {  // (value, weight)
  if (vw.empty()) return 0.0;
  std::sort(vw.begin(), vw.end());
  double total = 0;
  for (const auto& p : vw) total += p.second;
  double acc = 0;
  for (const auto& p : vw) {
    acc += p.second;
    if (acc >= 0.5 * total) return p.first;
  }
  return vw.back().first;
}

// The network's log depth x as a function of the track's y (the points measure better than the
// network, so the noise is put in x): x = y + g + s (y - y0), Huber IRLS, s = 0 without `exponent`.
// Regressing y on x instead would shrink the slope by the network's own error at the points
// (errors in variables: the fit then pulls far depth in where it should push it out).
struct Model {
  double s = 0.0, g = 0.0, y0 = 0.0;
  double X(double y) const { return y + g + s * (y - y0); }  // expected network log depth
  // The correction as applied: log D' = x + c + (a - 1)(x - pivot), the inverse of X.
  double a() const { return 1.0 / (1.0 + s); }
  double c() const { return -g; }
  double pivot() const { return y0 + g; }
};

Model Fit(const std::vector<Sample>& q, double y0, bool exponent, const TrackDepthCorrectionOptions& o) {
  Model m;
  m.y0 = y0;
  std::vector<std::pair<double, double>> r;
  for (const Sample& p : q) r.push_back({p.x - p.y, p.w});
  m.g = WeightedMedian(r);
  // |a - 1| <= max_exponent_delta with a = 1 / (1 + s).
  const double s_lo = 1.0 / (1.0 + o.max_exponent_delta) - 1.0;
  const double s_hi = o.max_exponent_delta < 1 ? 1.0 / (1.0 - o.max_exponent_delta) - 1.0 : 1e9;
  for (int it = 0; it < 20; ++it) {
    double sw = 0, sd = 0, se = 0, sdd = 0, sde = 0;
    for (const Sample& p : q) {
      const double res = p.x - m.X(p.y);
      const double h = std::abs(res) <= o.huber_log ? 1.0 : o.huber_log / std::abs(res);
      const double w = p.w * h, d = p.y - y0, e = p.x - p.y;
      sw += w, sd += w * d, se += w * e, sdd += w * d * d, sde += w * d * e;
    }
    if (sw <= 0) break;
    const double var = sdd / sw - (sd / sw) * (sd / sw);
    double slope = 0.0;
    if (exponent && var > 1e-6) slope = (sde / sw - (sd / sw) * (se / sw)) / var;
    m.s = std::clamp(slope, s_lo, s_hi);
    m.g = std::clamp((se - m.s * sd) / sw, -o.max_log_scale, o.max_log_scale);
  }
  return m;
}

// Weighted mean |x - X(y)| (with m) or |x - y| (without): in the network's log depth.
double MeanAbs(const std::vector<Sample>& q, const Model* m) {
  double sw = 0, se = 0;
  for (const Sample& p : q) {
    sw += p.w;
    se += p.w * std::abs(p.x - (m ? m->X(p.y) : p.y));
  }
  return sw > 0 ? se / sw : 0.0;
}

}  // namespace

Status TrackDepthCorrectionOptions::Validate(const std::string& context) const {
  auto bad = [&](const char* key, const char* what) { return InvalidArgument(context + "." + key + " " + what); };
  if (min_points < 4 || min_points > 1000000) return bad("min_points", "must be in 4..1000000");
  if (!(max_exponent_delta >= 0) || max_exponent_delta > 1) return bad("max_exponent_delta", "must be in [0, 1]");
  if (!(max_log_scale >= 0) || max_log_scale > 3) return bad("max_log_scale", "must be in [0, 3]");
  if (!(huber_log > 0) || huber_log > 1) return bad("huber_log", "must be in (0, 1]");
  return Status::Ok();
}

TrackDepthFit FitTrackDepthCorrection(const cv::Mat& depth_m, const std::vector<SparseDepthPoint>& points,
                                      const TrackDepthCorrectionOptions& o) {
  TrackDepthFit f;
  if (depth_m.type() != CV_32F) {
    f.note = "depth is not CV_32F";
    return f;
  }
  std::vector<Sample> s;
  for (const SparseDepthPoint& p : points) {
    const double d = DepthAt(depth_m, p.u, p.v);
    if (d > 0 && p.depth_m > 0 && p.weight > 0 && std::isfinite(p.depth_m)) s.push_back({std::log(d), std::log(p.depth_m), p.weight});
  }
  f.points = static_cast<int>(s.size());
  if (f.points < o.min_points) {
    f.note = "fewer than " + std::to_string(o.min_points) + " points";
    return f;
  }
  std::vector<std::pair<double, double>> yw;
  for (const Sample& q : s) yw.push_back({q.y, q.w});
  const double y0 = WeightedMedian(yw);
  // Two folds by the points' order; each half predicted by the fit to the other.
  std::vector<Sample> half[2];
  for (size_t i = 0; i < s.size(); ++i) half[i % 2].push_back(s[i]);
  auto cross_validated = [&](bool exponent) {
    double e = 0;
    for (int k = 0; k < 2; ++k) {
      const Model m = Fit(half[1 - k], y0, exponent, o);
      e += MeanAbs(half[k], &m) * static_cast<double>(half[k].size());
    }
    return e / static_cast<double>(s.size());
  };
  f.residual_before = MeanAbs(s, nullptr);
  f.cv_residual_before = f.residual_before;
  const double cv_scale = cross_validated(false);
  const double cv_power = o.fit_exponent ? cross_validated(true) : cv_scale + 1.0;
  const bool power = cv_power < cv_scale;
  f.cv_residual_after = power ? cv_power : cv_scale;
  if (!(f.cv_residual_after < f.cv_residual_before)) {
    f.note = "the correction does not predict held-out points better";
    f.residual_after = f.residual_before;
    f.pivot_m = std::exp(y0);
    return f;
  }
  const Model m = Fit(s, y0, power, o);
  f.exponent = m.a();
  f.log_scale = m.c();
  f.pivot_m = std::exp(m.pivot());
  f.residual_after = MeanAbs(s, &m);
  f.applied = true;
  return f;
}

cv::Mat ApplyTrackDepthCorrection(const cv::Mat& depth_m, const TrackDepthFit& fit) {
  cv::Mat out = depth_m.clone();
  if (!fit.applied || depth_m.type() != CV_32F) return out;
  const double x0 = std::log(fit.pivot_m), b = fit.exponent - 1.0;
  out.forEach<float>([&](float& z, const int*) {
    if (z > 0 && std::isfinite(z)) z = static_cast<float>(z * std::exp(fit.log_scale + b * (std::log(z) - x0)));
  });
  return out;
}

}  // namespace movedepth
