// `movedepth eval-traj`: trajectory metrics of an estimate against ground truth.
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "format_util.h"
#include "movedepth/apps/commands.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/trajectory_metrics.h"

namespace movedepth {
namespace {

struct Loaded {
  bool timed = false;
  std::vector<TimedPose> poses;  // timestamps are the line index when not timed
};

// "kitti" or "tum" from the count of numbers on the first data line.
Result<std::string> DetectFormat(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open trajectory file");
  for (std::string line; std::getline(in, line);) {
    const size_t p = line.find_first_not_of(" \t\r");
    if (p == std::string::npos || line[p] == '#') continue;
    std::istringstream s(line);
    int n = 0;
    for (std::string tok; s >> tok;) ++n;
    if (n == 12) return std::string("kitti");
    if (n == 8) return std::string("tum");
    return ParseError(path + ": first pose line has " + std::to_string(n) +
                      " numbers; expected 12 (KITTI) or 8 (TUM); pass --format to say which");
  }
  return ParseError(path + ": no poses");
}

Result<Loaded> Load(const std::string& path, const std::string& format) {
  std::string f = format;
  if (f == "auto") {
    MOVEDEPTH_ASSIGN_OR_RETURN(f, DetectFormat(path));
  }
  Loaded l;
  if (f == "tum") {
    l.timed = true;
    MOVEDEPTH_ASSIGN_OR_RETURN(l.poses, ReadTumTrajectory(path));
  } else if (f == "kitti") {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Pose3> p, ReadKittiTrajectory(path));
    for (size_t i = 0; i < p.size(); ++i) l.poses.push_back({static_cast<double>(i), p[i]});
  } else {
    return InvalidArgument("--format: '" + format + "' is not one of auto, kitti, tum");
  }
  return l;
}

nlohmann::json StatsJson(const ErrorStats& s) {
  return {{"count", s.count}, {"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"max", s.max}};
}

nlohmann::json SegmentsJson(const SegmentErrors& s) {
  nlohmann::json per = nlohmann::json::array();
  for (const auto& p : s.per_length) {
    per.push_back({{"length_m", p.length_m}, {"segments", p.segments}, {"t_err_pct", p.t_err_pct},
                   {"r_err_deg_per_100m", p.r_err_deg_per_100m}});
  }
  return {{"segments", s.segments}, {"t_err_pct", s.t_err_pct}, {"r_err_deg_per_100m", s.r_err_deg_per_100m},
          {"per_length", per}};
}

}  // namespace

// Bird's-eye view (world x right, z forward; up in the image = +z) of the trajectories, each
// relative to its first pose, with a 10 m grid. Colours: ground truth black, estimate red,
// comparison blue.
static Status WriteTrajectoryPlot(const std::string& path, const std::vector<std::pair<std::string, std::vector<Pose3>>>& tracks) {
  double x0 = 1e30, x1 = -1e30, z0 = 1e30, z1 = -1e30;
  for (const auto& t : tracks) {
    for (const Pose3& p : t.second) {
      x0 = std::min(x0, p.translation().x()), x1 = std::max(x1, p.translation().x());
      z0 = std::min(z0, p.translation().z()), z1 = std::max(z1, p.translation().z());
    }
  }
  const int W = 800, H = 800, m = 50;
  const double span = std::max({x1 - x0, z1 - z0, 1.0});
  const double s = (W - 2 * m) / span;
  const double cx = 0.5 * (x0 + x1), cz = 0.5 * (z0 + z1);
  auto px = [&](const Eigen::Vector3d& t) {
    return cv::Point(static_cast<int>(W / 2 + (t.x() - cx) * s), static_cast<int>(H / 2 - (t.z() - cz) * s));
  };
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  for (double g = std::floor((cx - span) / 10) * 10; g <= cx + span; g += 10) {
    const int u = static_cast<int>(W / 2 + (g - cx) * s);
    cv::line(img, {u, 0}, {u, H}, cv::Scalar(235, 235, 235));
  }
  for (double g = std::floor((cz - span) / 10) * 10; g <= cz + span; g += 10) {
    const int v = static_cast<int>(H / 2 - (g - cz) * s);
    cv::line(img, {0, v}, {W, v}, cv::Scalar(235, 235, 235));
  }
  const cv::Scalar colours[3] = {cv::Scalar(0, 0, 0), cv::Scalar(40, 40, 220), cv::Scalar(220, 120, 30)};
  for (size_t i = 0; i < tracks.size(); ++i) {
    std::vector<cv::Point> line;
    for (const Pose3& p : tracks[i].second) line.push_back(px(p.translation()));
    cv::polylines(img, line, false, colours[i % 3], 2, cv::LINE_AA);
    cv::putText(img, tracks[i].first, cv::Point(m, 25 + 22 * static_cast<int>(i)), cv::FONT_HERSHEY_SIMPLEX, 0.55,
                colours[i % 3], 1, cv::LINE_AA);
  }
  cv::putText(img, "bird's eye (x right, z forward), grid 10 m, no alignment", cv::Point(m, H - 15),
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(90, 90, 90), 1, cv::LINE_AA);
  return WriteImageAtomically(path, img);
}

Status RunEvalTraj(const EvalTrajOptions& o, std::ostream& out) {
  if (o.est.empty() || o.gt.empty()) return InvalidArgument("eval-traj needs --est and --gt");
  if (o.origin != "first" && o.origin != "as_is") {
    return InvalidArgument("--origin: '" + o.origin + "' is not one of first, as_is");
  }
  if (o.step_frames < 1) return InvalidArgument("--step must be >= 1");
  MOVEDEPTH_ASSIGN_OR_RETURN(Loaded est, Load(o.est, o.format));
  MOVEDEPTH_ASSIGN_OR_RETURN(Loaded gt, Load(o.gt, o.format));
  std::vector<Pose3> e, g;
  std::string matching;
  int unmatched = 0;
  if (est.timed && gt.timed) {
    MOVEDEPTH_ASSIGN_OR_RETURN(Association a, AssociateByTimestamp(est.poses, gt.poses, o.t_max_diff_s, o.t_offset_s));
    e = std::move(a.est);
    g = std::move(a.gt);
    unmatched = a.unmatched_est;
    matching = "timestamps (max difference " + std::to_string(o.t_max_diff_s) + " s, offset " +
               std::to_string(o.t_offset_s) + " s)";
  } else {
    if (est.poses.size() != gt.poses.size()) {
      return InvalidArgument("poses correspond by index unless both files are TUM, but " + o.est + " has " +
                             std::to_string(est.poses.size()) + " and " + o.gt + " has " +
                             std::to_string(gt.poses.size()));
    }
    for (size_t i = 0; i < est.poses.size(); ++i) {
      e.push_back(est.poses[i].world_from_cam);
      g.push_back(gt.poses[i].world_from_cam);
    }
    matching = "index";
  }
  if (e.size() < 2) return InvalidArgument("eval-traj needs at least 2 matched poses, have " + std::to_string(e.size()));
  if (o.origin == "first") {
    const Pose3 e0 = e.front().inverse(), g0 = g.front().inverse();
    for (Pose3& p : e) p = e0 * p;
    for (Pose3& p : g) p = g0 * p;
  }

  nlohmann::json report = {{"est", o.est}, {"gt", o.gt}, {"matching", matching}, {"matched_poses", e.size()},
                           {"unmatched_est", unmatched}, {"origin", o.origin}, {"units", "metres, degrees"},
                           {"gt_distance_m", PathLengthM(g)}, {"est_distance_m", PathLengthM(e)},
                           {"command", o.command_line}};
  std::string table = "trajectory metrics: " + std::to_string(e.size()) + " poses matched by " + matching + "\n" +
                      Fmt("  distance: ground truth %.2f m, estimate %.2f m\n", PathLengthM(g), PathLengthM(e));
  double sim3_scale = 1.0;
  for (AlignmentKind k : {AlignmentKind::kNone, AlignmentKind::kSE3, AlignmentKind::kSim3}) {
    MOVEDEPTH_ASSIGN_OR_RETURN(AteStats a, ComputeAte(e, g, k));
    report["ate"][AlignmentKindName(k)] = {{"rmse_m", a.rmse_m}, {"mean_m", a.mean_m}, {"median_m", a.median_m},
                                           {"max_m", a.max_m}, {"scale", a.gt_from_est.scale}};
    char name[16];
    std::snprintf(name, sizeof(name), "%-5s", AlignmentKindName(k));
    table += std::string("  ATE ") + name +
             Fmt(" rmse %8.3f m  median %8.3f m  max %8.3f m", a.rmse_m, a.median_m, a.max_m);
    if (k == AlignmentKind::kSim3) {
      sim3_scale = a.gt_from_est.scale;
      table += Fmt("  (scale %.4f)", sim3_scale);
    }
    table += "\n";
  }
  if (o.correct_scale) {
    for (Pose3& p : e) p.translation() *= sim3_scale;
    report["scale_corrected"] = sim3_scale;
    table += Fmt("  RPE and segment errors below after scaling the estimate by %.4f\n", sim3_scale);
  }
  for (int delta : {1, 10}) {
    if (delta >= static_cast<int>(e.size())) continue;
    MOVEDEPTH_ASSIGN_OR_RETURN(RpeStats r, ComputeRpe(e, g, delta));
    report["rpe"][std::to_string(delta) + "_frames"] = {{"translation_m", StatsJson(r.translation_m)},
                                                         {"rotation_deg", StatsJson(r.rotation_deg)}};
    table += Fmt("  RPE %2.0f frames: translation rmse %.4f m (median %.4f), rotation rmse %.4f deg\n", delta,
                 r.translation_m.rmse, r.translation_m.median, r.rotation_deg.rmse);
  }
  const struct {
    const char* key;
    const char* label;
    std::vector<double> lengths;
  } sets[] = {{"kitti_segments", "KITTI segments 100..800 m", KittiSegmentLengths()},
              {"short_segments", "short segments 10/20/50 m (not comparable with KITTI)", ShortSegmentLengths()}};
  for (const auto& set : sets) {
    Result<SegmentErrors> s = ComputeSegmentErrors(e, g, set.lengths, o.step_frames);
    if (!s.ok()) {
      report[set.key] = nullptr;
      table += std::string("  ") + set.label + ": none (" + s.status().message() + ")\n";
      continue;
    }
    report[set.key] = SegmentsJson(*s);
    table += std::string("  ") + set.label + Fmt(": t_err %.3f %%, r_err %.4f deg/100 m over %.0f segments\n",
                                                 s->t_err_pct, s->r_err_deg_per_100m, s->segments);
  }
  out << table;
  if (!o.out.empty()) MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out, report.dump(2) + "\n"));
  if (!o.plot.empty()) {
    std::vector<std::pair<std::string, std::vector<Pose3>>> tracks = {{"ground truth: " + o.gt, g},
                                                                      {"estimate: " + o.est, e}};
    if (!o.compare.empty()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(Loaded c, Load(o.compare, o.format));
      std::vector<Pose3> cp;
      for (const auto& p : c.poses) cp.push_back(p.world_from_cam);
      if (!cp.empty() && o.origin == "first") {
        const Pose3 c0 = cp.front().inverse();
        for (Pose3& p : cp) p = c0 * p;
      }
      tracks.push_back({"compare: " + o.compare, cp});
    }
    MOVEDEPTH_RETURN_IF_ERROR(WriteTrajectoryPlot(o.plot, tracks));
  }
  return Status::Ok();
}

}  // namespace movedepth
