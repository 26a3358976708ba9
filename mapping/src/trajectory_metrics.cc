#include "movedepth/mapping/trajectory_metrics.h"

#include <algorithm>
#include <cmath>

namespace movedepth {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

Status CheckPair(const std::vector<Pose3>& est, const std::vector<Pose3>& gt, const char* what) {
  if (est.size() != gt.size()) {
    return InvalidArgument(std::string(what) + " needs corresponding poses: " + std::to_string(est.size()) +
                           " estimated vs " + std::to_string(gt.size()) + " ground truth");
  }
  if (est.size() < 2) return InvalidArgument(std::string(what) + " needs at least 2 poses");
  return Status::Ok();
}

}  // namespace

Result<ErrorStats> SummarizeErrors(std::vector<double> e) {
  if (e.empty()) return InvalidArgument("no errors to summarise");
  ErrorStats s;
  s.count = static_cast<int>(e.size());
  double sq = 0;
  for (double v : e) {
    sq += v * v;
    s.mean += v;
    s.max = std::max(s.max, v);
  }
  s.rmse = std::sqrt(sq / e.size());
  s.mean /= e.size();
  std::sort(e.begin(), e.end());
  s.median = e.size() % 2 ? e[e.size() / 2] : 0.5 * (e[e.size() / 2 - 1] + e[e.size() / 2]);
  return s;
}

Result<RpeStats> ComputeRpe(const std::vector<Pose3>& est, const std::vector<Pose3>& gt, int delta) {
  MOVEDEPTH_RETURN_IF_ERROR(CheckPair(est, gt, "RPE"));
  if (delta < 1) return InvalidArgument("RPE delta must be >= 1 frame");
  if (delta >= static_cast<int>(est.size())) {
    return InvalidArgument("RPE over " + std::to_string(delta) + " frames needs more than " +
                           std::to_string(delta) + " poses, have " + std::to_string(est.size()));
  }
  std::vector<double> et, er;
  for (size_t i = 0; i + delta < est.size(); ++i) {
    const Pose3 e = (gt[i].inverse() * gt[i + delta]).inverse() * (est[i].inverse() * est[i + delta]);
    et.push_back(e.translation().norm());
    er.push_back(RotationAngleRad(e) * kRadToDeg);
  }
  RpeStats s;
  s.delta_frames = delta;
  MOVEDEPTH_ASSIGN_OR_RETURN(s.translation_m, SummarizeErrors(et));
  MOVEDEPTH_ASSIGN_OR_RETURN(s.rotation_deg, SummarizeErrors(er));
  return s;
}

std::vector<double> KittiSegmentLengths() { return {100, 200, 300, 400, 500, 600, 700, 800}; }
std::vector<double> ShortSegmentLengths() { return {10, 20, 50}; }

Result<SegmentErrors> ComputeSegmentErrors(const std::vector<Pose3>& est, const std::vector<Pose3>& gt,
                                           const std::vector<double>& lengths, int step) {
  MOVEDEPTH_RETURN_IF_ERROR(CheckPair(est, gt, "segment errors"));
  if (step < 1) return InvalidArgument("segment errors: step must be >= 1 frame");
  if (lengths.empty()) return InvalidArgument("segment errors: no segment lengths");
  const int n = static_cast<int>(gt.size());
  std::vector<double> dist(n, 0.0);  // ground-truth path length up to each frame
  for (int i = 1; i < n; ++i) dist[i] = dist[i - 1] + (gt[i].translation() - gt[i - 1].translation()).norm();
  SegmentErrors out;
  double t_sum = 0, r_sum = 0;
  for (double len : lengths) {
    if (!(len > 0)) return InvalidArgument("segment errors: lengths must be positive");
    SegmentLengthErrors pl;
    pl.length_m = len;
    double pt = 0, pr = 0;
    for (int first = 0; first < n; first += step) {
      // First frame whose path distance from `first` exceeds the length (the devkit's rule).
      const auto it = std::upper_bound(dist.begin() + first, dist.end(), dist[first] + len);
      if (it == dist.end()) break;  // later first frames have even less path left
      const int last = static_cast<int>(it - dist.begin());
      const Pose3 delta_gt = gt[first].inverse() * gt[last];
      const Pose3 delta_est = est[first].inverse() * est[last];
      const Pose3 err = delta_est.inverse() * delta_gt;
      pt += err.translation().norm() / len;
      pr += RotationAngleRad(err) / len;
      ++pl.segments;
    }
    if (pl.segments > 0) {
      pl.t_err_pct = 100.0 * pt / pl.segments;
      pl.r_err_deg_per_100m = 100.0 * kRadToDeg * pr / pl.segments;
    }
    t_sum += pt;
    r_sum += pr;
    out.segments += pl.segments;
    out.per_length.push_back(pl);
  }
  if (out.segments == 0) {
    return InvalidArgument("segment errors: the ground-truth path (" + std::to_string(dist.back()) +
                           " m) is shorter than every segment length");
  }
  out.t_err_pct = 100.0 * t_sum / out.segments;
  out.r_err_deg_per_100m = 100.0 * kRadToDeg * r_sum / out.segments;
  return out;
}

Result<Association> AssociateByTimestamp(const std::vector<TimedPose>& est, const std::vector<TimedPose>& gt,
                                         double max_diff, double offset) {
  if (est.empty() || gt.empty()) return InvalidArgument("association needs two non-empty trajectories");
  if (!(max_diff >= 0)) return InvalidArgument("association: the maximum time difference must be >= 0");
  // Candidate pairs within the tolerance, closest first; greedy unique matching (as the TUM
  // benchmark's associate.py does).
  struct Cand { double diff; size_t e, g; };
  std::vector<Cand> cands;
  for (size_t e = 0; e < est.size(); ++e) {
    const double t = est[e].timestamp_s + offset;
    auto lo = std::lower_bound(gt.begin(), gt.end(), t - max_diff,
                               [](const TimedPose& p, double v) { return p.timestamp_s < v; });
    for (auto it = lo; it != gt.end() && it->timestamp_s <= t + max_diff; ++it) {
      cands.push_back({std::abs(it->timestamp_s - t), e, static_cast<size_t>(it - gt.begin())});
    }
  }
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) {
    return a.diff != b.diff ? a.diff < b.diff : a.e < b.e;
  });
  std::vector<long> match(est.size(), -1);
  std::vector<bool> used(gt.size(), false);
  for (const Cand& c : cands) {
    if (match[c.e] >= 0 || used[c.g]) continue;
    match[c.e] = static_cast<long>(c.g);
    used[c.g] = true;
  }
  Association a;
  for (size_t e = 0; e < est.size(); ++e) {
    if (match[e] < 0) {
      ++a.unmatched_est;
      continue;
    }
    a.est.push_back(est[e].world_from_cam);
    a.gt.push_back(gt[match[e]].world_from_cam);
    a.timestamps_s.push_back(est[e].timestamp_s);
  }
  if (a.est.empty()) {
    return NotFound("association: no estimated timestamp lies within " + std::to_string(max_diff) +
                    " s of a ground-truth timestamp (estimated " + std::to_string(est.front().timestamp_s) + ".." +
                    std::to_string(est.back().timestamp_s) + " s, ground truth " +
                    std::to_string(gt.front().timestamp_s) + ".." + std::to_string(gt.back().timestamp_s) +
                    " s; see --t-offset and --t-max-diff)");
  }
  return a;
}

}  // namespace movedepth
