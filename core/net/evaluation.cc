#include "movedepth/net/evaluation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "movedepth/net/depth_estimator.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/core/synth_layout.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/sources.h"

namespace movedepth {
namespace {

struct Stats {
  std::vector<double> ratios;
  void Add(double r) { ratios.push_back(r); }
  size_t size() const { return ratios.size(); }
  // NaN when empty.
  double Mean() const {
    double s = 0;
    for (double x : ratios) s += x;
    return ratios.empty() ? std::nan("") : s / ratios.size();
  }
  double Median() const {
    if (ratios.empty()) return std::nan("");
    std::vector<double> v = ratios;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  }
  nlohmann::json Json() const {
    if (ratios.empty()) return nullptr;
    std::vector<double> v = ratios;
    std::sort(v.begin(), v.end());
    const double mean = Mean();
    double sq = 0;
    for (double x : v) sq += (x - mean) * (x - mean);
    return {{"median", v[v.size() / 2]}, {"std", std::sqrt(sq / v.size())}, {"min", v.front()}, {"max", v.back()}};
  }
};

// U (the fusion's weight of the monocular depth) over the scored pixels: ten bins over [0, 1].
struct UHistogram {
  std::array<double, 10> counts{};
  double sum = 0, n = 0;
  void Add(const cv::Mat& u, const cv::Mat& mask) {
    for (int r = 0; r < u.rows; ++r) {
      const float* pu = u.ptr<float>(r);
      const uint8_t* pm = mask.ptr<uint8_t>(r);
      for (int c = 0; c < u.cols; ++c) {
        if (!pm[c]) continue;
        const double v = std::clamp(static_cast<double>(pu[c]), 0.0, 1.0);
        counts[std::min(9, static_cast<int>(v * 10))] += 1;
        sum += v;
        n += 1;
      }
    }
  }
  double Mean() const { return n > 0 ? sum / n : 0.0; }
  double FractionAbove(double t) const {
    double a = 0;
    for (int b = static_cast<int>(t * 10); b < 10; ++b) a += counts[b];
    return n > 0 ? a / n : 0.0;
  }
  nlohmann::json Json() const {
    std::vector<double> f;
    for (double c : counts) f.push_back(n > 0 ? c / n : 0.0);
    return {{"bins", "[0, 0.1), [0.1, 0.2), ..., [0.9, 1]"}, {"fractions", f}, {"mean", Mean()},
            {"fraction_above_0.5", FractionAbove(0.5)}, {"pixels", n}};
  }
};

// PoseNet's relative pose of each scored pair against the ground truth (sources with poses):
// rotation angles (degrees), translation lengths (metres; PoseNet's x velocity_ratio) and the
// rotation error angle. Stops are pairs whose true translation is under 5 cm, cruising over 0.5 m.
struct PoseVsTruth {
  Stats rot_truth, rot_est, rot_err, t_truth, t_est, v_stop, v_cruise;
  void Add(const Pose3& truth, const Pose3& est, double velocity_ratio) {
    constexpr double kDeg = 180.0 / M_PI;
    rot_truth.Add(RotationAngleRad(truth) * kDeg);
    rot_est.Add(RotationAngleRad(est) * kDeg);
    Pose3 diff = Pose3::Identity();
    diff.linear() = est.linear().transpose() * truth.linear();
    rot_err.Add(RotationAngleRad(diff) * kDeg);
    const double tt = truth.translation().norm(), te = velocity_ratio * est.translation().norm();
    t_truth.Add(tt);
    t_est.Add(te);
    if (tt < 0.05) v_stop.Add(te);
    if (tt > 0.5) v_cruise.Add(te);
  }
  nlohmann::json Json() const {
    auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
    return {{"pairs", rot_truth.size()},
            {"rotation_deg",
             {{"truth_mean", num(rot_truth.Mean())}, {"posenet_mean", num(rot_est.Mean())},
              {"posenet_over_truth", num(rot_est.Mean() / rot_truth.Mean())}, {"error_mean", num(rot_err.Mean())},
              {"error_median", num(rot_err.Median())}, {"error_mean_over_truth_mean", num(rot_err.Mean() / rot_truth.Mean())}}},
            {"translation_m",
             {{"truth_mean", num(t_truth.Mean())}, {"posenet_mean", num(t_est.Mean())},
              {"posenet_over_truth", num(t_est.Mean() / t_truth.Mean())}}},
            {"stops", {{"pairs", v_stop.size()}, {"posenet_m_mean", num(v_stop.Mean())}}},
            {"cruising", {{"pairs", v_cruise.size()}, {"posenet_m_mean", num(v_cruise.Mean())}}},
            {"stop_over_cruising", num(v_stop.Mean() / v_cruise.Mean())},
            {"note", "PoseNet translation in metres = |t| x the profile's velocity_ratio; stops: true translation < 0.05 m, "
                     "cruising: > 0.5 m"}};
  }
};

nlohmann::json MetricsJson(const DepthMetrics& m) {
  return {{"abs_rel", m.abs_rel}, {"sq_rel", m.sq_rel}, {"rmse", m.rmse}, {"rmse_log", m.rmse_log},
          {"a1", m.a1}, {"a2", m.a2}, {"a3", m.a3}, {"images", m.count}};
}

}  // namespace

Result<EvalReport> EvaluateDepth(const EvalOptions& o) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<KittiRawSource> src, KittiRawSource::Open(o.input, 2));
  EstimatorOptions eo;
  eo.threads = o.threads;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<DepthEstimator> est, DepthEstimator::Load(o.model, eo));
  const std::string dense_dir = o.input + "/" + synth_layout::kDenseDepthDir;
  std::string gt = o.gt;
  if (gt == "auto") gt = IsDirectory(dense_dir) ? "dense" : "velodyne";
  if (gt != "dense" && gt != "velodyne") return InvalidArgument("--gt must be auto, dense or velodyne");
  const bool garg = o.crop == "auto" ? gt == "velodyne" : o.crop == "garg";
  if (o.crop != "auto" && o.crop != "garg" && o.crop != "none") return InvalidArgument("--crop must be auto, garg or none");

  // Frames to evaluate.
  std::vector<int> frames;
  if (!o.split.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<SplitEntry> split, ReadSplitFile(o.split));
    const std::string drive = std::filesystem::path(o.input).lexically_normal().filename().string();
    for (const SplitEntry& e : split) {
      if (std::filesystem::path(e.folder).filename().string() != drive) continue;
      const int idx = src->IndexOfFrameNumber(e.frame);
      if (idx < 0) return InvalidArgument(o.split + ": frame " + std::to_string(e.frame) + " is not in " + o.input);
      frames.push_back(idx);
    }
    if (frames.empty()) return InvalidArgument(o.split + ": no entry names the drive " + drive);
  } else {
    for (int i = 0; i < src->NumFrames(); i += std::max(1, o.stride)) {
      if (gt == "dense" || FileExists(src->VelodynePath(i))) frames.push_back(i);
    }
  }
  if (frames.empty()) return InvalidArgument(o.input + ": no frame has ground truth");

  // Synthetic frame kinds.
  std::vector<double> speed(src->NumFrames(), -1.0);
  std::vector<int> moving(src->NumFrames(), 0);
  if (FileExists(synth_layout::MetadataPath(o.input))) {
    std::ifstream in(synth_layout::MetadataPath(o.input));
    try {
      const nlohmann::json meta = nlohmann::json::parse(in);
      for (const auto& f : meta.at("per_frame")) {
        const int i = f.at("index").get<int>();
        if (i >= 0 && i < src->NumFrames()) {
          speed[i] = f.at("speed_mps").get<double>();
          moving[i] = f.at("moving_pixels").get<int>();
        }
      }
    } catch (const nlohmann::json::exception& e) {
      return ParseError(synth_layout::MetadataPath(o.input) + ": " + e.what());
    }
  }

  const char* modes[4] = {"mono", "mvs_fixed", "mvs", "fused"};
  std::map<std::string, DepthMetricsAccumulator> acc;
  std::map<std::string, Stats> ratios;
  VelodyneDepthOptions vo;
  vo.convention = o.convention;
  Progress progress("eval", static_cast<int>(frames.size()));
  progress.set_enabled(o.progress);
  nlohmann::json per_frame = nlohmann::json::array();
  nlohmann::json no_gt = nlohmann::json::array();  // frames not scored, with the reason
  int done = 0;
  int known_speed_frames = 0;  // frames whose guidance used speed x dt (the rest: PoseNet)
  int truth_pose_frames = 0;   // frames whose cost volume warped with the ground-truth pose
  int file_pose_frames = 0;    // ... with the poses of o.cost_volume_poses
  std::vector<Pose3> file_poses;
  if (!o.cost_volume_poses.empty()) {
    if (o.truth_pose || o.wrong_source || o.two_sided) {
      return InvalidArgument(std::string("--poses and --") +
                             (o.truth_pose ? "truth-pose" : o.wrong_source ? "wrong-source" : "two-sided") +
                             " exclude each other");
    }
    MOVEDEPTH_ASSIGN_OR_RETURN(file_poses, ReadKittiTrajectory(o.cost_volume_poses));
    if (static_cast<int>(file_poses.size()) != src->NumFrames()) {
      return InvalidArgument(o.cost_volume_poses + ": " + std::to_string(file_poses.size()) + " poses for " +
                             std::to_string(src->NumFrames()) + " frames of " + o.input + " (one line per frame)");
    }
  }
  int two_sided_frames = 0;    // frames whose cost volume also had the frame t + gap
  Stats translation;           // PoseNet's |t| (network units) over frames with a source
  Stats source_gaps;           // the gap each frame's source was taken at
  PoseVsTruth pose_vs_truth;   // where the source has ground-truth poses
  std::map<std::string, UHistogram> u_hist;  // per group (all, slow_static, ..., moving_pixels)
  // Distance-selected sources: each frame's (timestamp, speed), read once.
  std::map<int, std::pair<double, double>> motion;
  auto gap_for_baseline = [&](int i, int max_gap) -> Result<int> {
    auto at = [&](int j) -> Result<std::pair<double, double>> {
      auto it = motion.find(j);
      if (it != motion.end()) return it->second;
      MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, src->Read(j));
      if (!f.speed_mps) {
        return InvalidArgument(o.input + ": --min-baseline needs the frames' speed; frame " + std::to_string(j) + " has none");
      }
      return motion[j] = {f.timestamp_s, *f.speed_mps};
    };
    double metres = 0;
    for (int g = 1; g <= max_gap; ++g) {
      MOVEDEPTH_ASSIGN_OR_RETURN(const auto a, at(i - g + 1));
      MOVEDEPTH_ASSIGN_OR_RETURN(const auto b, at(i - g));
      metres += 0.5 * (a.second + b.second) * (a.first - b.first);
      if (metres >= o.min_baseline_m) return g;
    }
    return max_gap;
  };
  for (int i : frames) {
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame cur, src->Read(i));
    std::optional<Frame> prev;
    int gap = std::min(std::max(1, o.source_gap), i);
    if (o.min_baseline_m > 0 && i > 0) {
      MOVEDEPTH_ASSIGN_OR_RETURN(gap, gap_for_baseline(i, gap));
    }
    if (i > 0) {
      MOVEDEPTH_ASSIGN_OR_RETURN(Frame p, src->Read(i - gap));
      prev = p;
    }
    cv::Mat gt_depth, moving_mask;
    if (gt == "dense") {
      MOVEDEPTH_ASSIGN_OR_RETURN(gt_depth, ReadDepthPng(synth_layout::DenseDepthPath(o.input, src->FrameNumber(i))));
      MOVEDEPTH_ASSIGN_OR_RETURN(moving_mask, synth_layout::ReadMovingMask(o.input, src->FrameNumber(i)));
    } else {
      Result<cv::Mat> g = src->GroundTruthDepth(i, vo);
      if (!g.ok() && g.status().code() == StatusCode::kNotFound) {
        no_gt.push_back({{"index", i}, {"reason", g.status().message()}});
        progress.Update(++done);
        continue;
      }
      MOVEDEPTH_ASSIGN_OR_RETURN(gt_depth, std::move(g));
    }
    if (gt_depth.size() != cur.image.size()) {
      return InvalidArgument("ground truth of frame " + std::to_string(i) + " is not at the image size");
    }
    const cv::Mat* prev_img = prev ? &prev->image : nullptr;
    std::optional<Frame> elsewhere;  // --wrong-source
    if (o.wrong_source && prev) {
      MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, src->Read((i + src->NumFrames() / 2) % src->NumFrames()));
      elsewhere = std::move(f);
    }
    EstimateOptions guided_opts;
    guided_opts.flip_average = o.flip_average;
    if (o.known_speed && prev && cur.speed_mps) {
      guided_opts.metric_translation_m = *cur.speed_mps * (cur.timestamp_s - prev->timestamp_s);
      ++known_speed_frames;
    }
    EstimateOptions fixed;
    fixed.fixed_half_width = o.fixed_half_width;
    fixed.flip_average = o.flip_average;
    // Ground-truth cam_j_from_cam_i (metres), where the drive has poses for both frames.
    auto truth_from_cur = [&](int j) -> std::optional<Pose3> {
      const std::optional<Pose3> w_from_j = src->GroundTruthWorldFromCam(j);
      const std::optional<Pose3> w_from_cur = src->GroundTruthWorldFromCam(i);
      if (!w_from_j || !w_from_cur) return std::nullopt;
      return w_from_j->inverse() * *w_from_cur;
    };
    const std::optional<Pose3> truth = prev ? truth_from_cur(i - gap) : std::nullopt;
    std::optional<Pose3> warp_from;  // prev_from_cur (metres) replacing PoseNet's in the cost volume
    if ((o.truth_pose || o.wrong_source) && prev) {
      if (!truth) {
        return InvalidArgument(o.input + ": " + (o.truth_pose ? "--truth-pose" : "--wrong-source") +
                               " needs ground-truth poses; frame " + std::to_string(i) +
                               " or " + std::to_string(i - gap) + " has none");
      }
      warp_from = *truth;
      ++truth_pose_frames;
    }
    if (!file_poses.empty() && prev) {
      warp_from = file_poses[i - gap].inverse() * file_poses[i];
      ++file_pose_frames;
    }
    if (warp_from) {  // the range takes its metres; the warp its translation in network units
      guided_opts.metric_translation_m = warp_from->translation().norm();
      warp_from->translation() /= est->profile().velocity_ratio;
      guided_opts.cost_volume_prev_from_cur = fixed.cost_volume_prev_from_cur = *warp_from;
    }
    if (elsewhere) {  // the cost volume sees another place; PoseNet and the range the true pair
      guided_opts.cost_volume_source = fixed.cost_volume_source = &elsewhere->image;
    }
    std::optional<Frame> next;  // --two-sided
    if (o.two_sided && prev && i + gap < src->NumFrames()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, src->Read(i + gap));
      next = std::move(f);
      guided_opts.next = fixed.next = &next->image;
      ++two_sided_frames;
      if (o.truth_pose) {
        std::optional<Pose3> next_from_cur = truth_from_cur(i + gap);
        if (!next_from_cur) {
          return InvalidArgument(o.input + ": --truth-pose needs ground-truth poses; frame " + std::to_string(i + gap) +
                                 " has none");
        }
        next_from_cur->translation() /= est->profile().velocity_ratio;
        guided_opts.cost_volume_next_from_cur = fixed.cost_volume_next_from_cur = next_from_cur;
      }
    }
    MOVEDEPTH_ASSIGN_OR_RETURN(DepthEstimate guided, est->Estimate(prev_img, cur.image, src->intrinsics(), guided_opts));
    MOVEDEPTH_ASSIGN_OR_RETURN(DepthEstimate fixed_est, est->Estimate(prev_img, cur.image, src->intrinsics(), fixed));
    const cv::Mat* preds[4] = {&guided.depth_mono, &fixed_est.depth_mvs, &guided.depth_mvs, &guided.depth_fused};
    const cv::Mat mask = EvalMask(gt_depth, o.min_depth, o.max_depth, garg);
    if (guided.uncertainty.type() == CV_32F && guided.uncertainty.size() == mask.size()) {
      for (const char* g : {"all", speed[i] < 0 ? "" : speed[i] < 1.0 ? "slow_static" : "cruising"}) {
        if (*g) u_hist[g].Add(guided.uncertainty, mask);
      }
      if (!moving_mask.empty()) {
        u_hist["moving_pixels"].Add(guided.uncertainty, EvalMask(gt_depth, o.min_depth, o.max_depth, garg, moving_mask));
      }
    }
    std::vector<std::string> groups = {"all"};
    if (speed[i] >= 0) groups.push_back(speed[i] < 1.0 ? "slow_static" : "cruising");
    if (moving[i] > 0) groups.push_back("moving_frames");
    nlohmann::json fj = {{"index", i}, {"frame", src->FrameNumber(i)}, {"speed_mps", speed[i]},
                         {"velocity", guided.velocity}, {"half_width", guided.range_half_width},
                         {"source_gap", prev ? gap : 0}};
    if (prev) {
      const double t = guided.cam_prev_from_cam_cur.translation().norm();
      fj["pose_translation"] = t;
      translation.Add(t);
      source_gaps.Add(gap);
      if (truth) {
        pose_vs_truth.Add(*truth, guided.cam_prev_from_cam_cur, est->profile().velocity_ratio);
        const PoseVsTruth& pv = pose_vs_truth;
        fj["pose_rotation_deg"] = {{"truth", pv.rot_truth.ratios.back()}, {"posenet", pv.rot_est.ratios.back()},
                                   {"error", pv.rot_err.ratios.back()}};
        fj["pose_translation_m"] = {{"truth", pv.t_truth.ratios.back()}, {"posenet", pv.t_est.ratios.back()}};
      }
    }
    for (int m = 0; m < 4; ++m) {
      double ratio = 1.0;
      const DepthMetrics dm = ImageDepthMetrics(gt_depth, *preds[m], mask, o.median_scaling, o.min_depth, o.max_depth, &ratio);
      if (dm.count == 0) {
        if (m == 0) no_gt.push_back({{"index", i}, {"reason", "no ground-truth pixel inside the crop and depth range"}});
        continue;
      }
      for (const std::string& g : groups) acc[std::string(modes[m]) + "/" + g].Add(dm);
      ratios[modes[m]].Add(ratio);
      fj[modes[m]] = {{"abs_rel", dm.abs_rel}, {"ratio", ratio}};
      if (!moving_mask.empty()) {
        const cv::Mat mm = EvalMask(gt_depth, o.min_depth, o.max_depth, garg, moving_mask);
        if (cv::countNonZero(mm) >= 50) {
          // Moving pixels alone, with the image's own ratio (the scale is a per-image quantity).
          cv::Mat scaled = *preds[m] * ratio;
          acc[std::string(modes[m]) + "/moving_pixels"].Add(
              ImageDepthMetrics(gt_depth, scaled, mm, false, o.min_depth, o.max_depth));
        }
      }
    }
    per_frame.push_back(fj);
    progress.Update(++done);
  }
  progress.Finish();

  EvalReport report;
  nlohmann::json results;
  for (auto& [key, a] : acc) {
    report.metrics[key] = a.Mean();
    results[key] = MetricsJson(report.metrics[key]);
  }
  nlohmann::json ratio_json;
  for (auto& [k, s] : ratios) ratio_json[k] = s.Json();
  const nlohmann::json j = {
      {"command", o.command_line},
      {"model", o.model},
      {"profile", est->profile().name},
      {"input", o.input},
      {"ground_truth", gt == "dense" ? "dense (camera z)" : std::string("velodyne, ") + GtDepthConventionName(o.convention)},
      {"crop", garg ? "garg" : "none"},
      {"depth_range_m", {o.min_depth, o.max_depth}},
      {"median_scaling", o.median_scaling},
      {"fixed_half_width", o.fixed_half_width},
      {"velocity_from", o.known_speed ? "known speed x dt where the frame has one, else PoseNet x velocity_ratio"
                                      : "PoseNet x velocity_ratio"},
      {"known_speed_frames", known_speed_frames},
      {"truth_pose_frames", truth_pose_frames},
      {"cost_volume_poses", o.cost_volume_poses}, {"file_pose_frames", file_pose_frames},
      {"wrong_source", o.wrong_source},
      {"flip_average", o.flip_average},
      {"two_sided_frames", two_sided_frames},
      {"source_gap", o.source_gap},
      {"min_baseline_m", o.min_baseline_m},
      {"source_gaps", source_gaps.Json()},
      {"pose_translation", translation.Json()},
      {"pose_vs_truth", pose_vs_truth.rot_truth.size() == 0 ? nlohmann::json(nullptr) : pose_vs_truth.Json()},
      {"uncertainty_histogram", [&] {
         nlohmann::json u = nlohmann::json::object();
         for (const auto& [g, h] : u_hist) u[g] = h.Json();
         return u;
       }()},
      {"frames", frames.size()},
      {"results", results},
      {"median_scaling_ratios", ratio_json},
      {"per_frame", per_frame},
      {"frames_without_ground_truth", no_gt}};
  report.json = j.dump(2) + "\n";
  char line[384];
  std::string t = "                         AbsRel  SqRel   RMSE   RMSElog  d1     d2     d3     images\n";
  for (const auto& [key, m] : report.metrics) {
    std::snprintf(line, sizeof(line), "%-24s %.4f  %.4f  %6.3f  %.4f  %.3f  %.3f  %.3f  %d\n", key.c_str(), m.abs_rel,
                  m.sq_rel, m.rmse, m.rmse_log, m.a1, m.a2, m.a3, m.count);
    t += line;
  }
  if (!translation.ratios.empty()) {
    const nlohmann::json tj = translation.Json();
    std::snprintf(line, sizeof(line), "PoseNet |t| (network units), source frame t-%d: median %.4f (min %.4f, max %.4f)\n",
                  std::max(1, o.source_gap), tj["median"].get<double>(), tj["min"].get<double>(), tj["max"].get<double>());
    t += line;
  }
  if (pose_vs_truth.rot_truth.size() > 0) {
    const PoseVsTruth& pv = pose_vs_truth;
    std::snprintf(line, sizeof(line),
                  "PoseNet vs truth (%zu pairs): rotation %.3f vs %.3f deg (error mean %.3f, median %.3f); "
                  "translation %.3f vs %.3f m; at stops %.3f m (%zu pairs), cruising %.3f m (%zu)\n",
                  pv.rot_truth.size(), pv.rot_est.Mean(), pv.rot_truth.Mean(), pv.rot_err.Mean(), pv.rot_err.Median(),
                  pv.t_est.Mean(), pv.t_truth.Mean(), pv.v_stop.Mean(), pv.v_stop.size(), pv.v_cruise.Mean(),
                  pv.v_cruise.size());
    t += line;
  }
  for (const auto& [g, h] : u_hist) {
    if (h.n == 0) continue;
    std::snprintf(line, sizeof(line), "U (fusion weight of mono), %-13s mean %.3f, %.1f %% of pixels above 0.5, %.1f %% below 0.1\n",
                  (g + ":").c_str(), h.Mean(), 100 * h.FractionAbove(0.5), 100 * (1 - h.FractionAbove(0.1)));
    t += line;
  }
  if (!no_gt.empty()) {
    t += std::to_string(no_gt.size()) + " of " + std::to_string(frames.size()) +
         " frames had no usable ground truth and are not scored (frames_without_ground_truth in the report), e.g. " +
         no_gt[0]["reason"].get<std::string>() + "\n";
  }
  report.table = t;
  return report;
}

}  // namespace movedepth
