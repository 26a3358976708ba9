#include "reconstruct_stages.h"

#include <chrono>
#include <algorithm>
#include <cstdio>
#include <map>

#include <opencv2/imgproc.hpp>

#include "movedepth/core/file_util.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/alignment.h"
#include "movedepth/mapping/geometric_refinement.h"
#include "movedepth/viz/colormap.h"
#include "movedepth/viz/map_video.h"
#include "movedepth/viz/video.h"

namespace movedepth::reconstruct {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

const std::vector<Pose3>& Poses(const FrontEndResult& fe) { return fe.odometry.track.world_from_cam; }

}  // namespace

void StageTimes::Add(const std::string& name, double seconds, nlohmann::json breakdown) {
  nlohmann::json s = {{"stage", name}, {"seconds", seconds}};
  if (!breakdown.is_null()) s["breakdown_seconds"] = std::move(breakdown);
  stages_.push_back(std::move(s));
}

std::string StageTimes::Table(double total_s, int frames, int threads) const {
  std::string table = "stage timings:";
  char line[160];
  for (const auto& s : stages_) {
    std::snprintf(line, sizeof(line), "\n  %-16s %8.2f s", s["stage"].get<std::string>().c_str(), s["seconds"].get<double>());
    table += line;
  }
  std::snprintf(line, sizeof(line), "\n  %-16s %8.2f s (%.2f frames/s, %d threads)", "total", total_s,
                total_s > 0 ? frames / total_s : 0.0, threads);
  return table + line;
}

Result<ReconstructConfig> EffectiveConfig(const ReconstructOptions& o) {
  std::vector<ConfigOverride> overrides = o.overrides;
  MOVEDEPTH_ASSIGN_OR_RETURN(ReconstructConfig c, LoadReconstructConfig(o.config_path, overrides));
  return c;
}

Result<Inputs> OpenInputs(const ReconstructOptions& o, const ReconstructConfig& config) {
  if (o.input.empty()) return InvalidArgument("--input: no input given");
  if (o.model.empty()) return InvalidArgument("--model: no network checkpoint given (the sample model is data_samples/model_lite.ckpt)");
  Inputs in;
  FrameSourceOptions so;
  so.path = o.input;
  so.kind = config.input.kind;
  so.calib_path = o.calib;
  so.camera = config.input.camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(in.source, OpenFrameSource(so));
  in.first = config.input.first_frame;
  if (in.first >= in.source->NumFrames()) {
    return InvalidArgument("input.first_frame = " + std::to_string(in.first) + " but " + o.input + " has " +
                           std::to_string(in.source->NumFrames()) + " frames");
  }
  in.end = in.source->NumFrames();
  if (config.input.max_frames > 0) in.end = std::min(in.end, in.first + config.input.max_frames);
  Status k_ok = in.source->intrinsics().ValidatePlausible();
  if (!k_ok.ok()) return k_ok.WithContext(o.calib.empty() ? in.source->Describe() : o.calib);
  EstimatorOptions eo;
  eo.threads = config.threads;
  MOVEDEPTH_ASSIGN_OR_RETURN(in.estimator, DepthEstimator::Load(o.model, eo, o.expected_profile));
  if (!config.speed_csv.empty()) {
    Result<SpeedLog> sl = SpeedLog::Load(config.speed_csv);
    if (!sl.ok()) return sl.status().WithContext("scale.speed_csv");
    in.speed_log = std::move(sl).value();
    // A log on another clock would silently leave every frame without speed (timestamps only:
    // nothing is decoded here).
    const std::optional<double> a = in.source->TimestampOf(in.first), b = in.source->TimestampOf(in.end - 1);
    if (a && b && (*b < in.speed_log->first_s() || *a > in.speed_log->last_s())) {
      char m[320];
      std::snprintf(m, sizeof(m),
                    ": the log covers t = %.3f .. %.3f s but the frames span %.3f .. %.3f s: no overlap (another clock?"
                    " timestamps must be on the frames' clock)",
                    in.speed_log->first_s(), in.speed_log->last_s(), *a, *b);
      return InvalidArgument(config.speed_csv + m);
    }
  }
  return in;
}

namespace {

nlohmann::json HeldOutJson(const HeldOutFigures& f) {
  return {{"loss", f.loss}, {"photometric", f.photometric}, {"depth_median_units", f.depth_median},
          {"translation_units", f.translation},
          {"metres_per_unit", f.metres_per_unit ? nlohmann::json(*f.metres_per_unit) : nullptr},
          {"metres_per_unit_spread", f.metres_per_unit_spread ? nlohmann::json(*f.metres_per_unit_spread) : nullptr},
          {"velocity_error_m", f.velocity_error_m ? nlohmann::json(*f.velocity_error_m) : nullptr},
          {"track_points", f.track_points},
          {"track_error_fused", f.track_error_fused ? nlohmann::json(*f.track_error_fused) : nullptr},
          {"track_error_mono", f.track_error_mono ? nlohmann::json(*f.track_error_mono) : nullptr},
          {"track_scale", f.track_scale ? nlohmann::json(*f.track_scale) : nullptr}};
}

}  // namespace

namespace {

// The kept frames of `fe` in order, each decoded once, and (with `fo.enabled`) each frame's flow
// points (mapping/flow_depth.h): the flows to the kept frames g before and after it, g = fo.gap ..
// fo.max_gap, triangulated with fe's poses (metres). Frames and flows stay in a window of
// max_gap frames around the one asked for (each pair's flows computed once, used by both of its
// frames), so memory does not grow with the video. Ask for frames in increasing order.
class CorrectionFrames {
 public:
  CorrectionFrames(const Inputs& in, const FrontEndResult& fe, const FlowDepthOptions& fo, bool flow)
      : in_(in), fe_(fe), fo_(fo), flow_(flow), k_(in.source->intrinsics()), window_(flow ? fo.max_gap : 0) {}

  // The frame now corrected is j: drops the frames and flows before j - window, which no later frame needs.
  void Advance(int j) {
    while (!images_.empty() && images_.begin()->first < j - window_) images_.erase(images_.begin());
    while (!flows_.empty() && flows_.begin()->first.first < j - window_) flows_.erase(flows_.begin());
  }

  // Frame j's image (8-bit BGR; with the flow, the intrinsics' size), decoded once while in the window.
  Result<const cv::Mat*> Image(int j) {
    auto it = images_.find(j);
    if (it == images_.end()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, in_.source->Read(fe_.source_indices[j]));
      if (f.image.type() != CV_8UC3 || (flow_ && (f.image.cols != k_.width || f.image.rows != k_.height))) {
        return InvalidArgument("frame " + std::to_string(fe_.source_indices[j]) + " is " + std::to_string(f.image.cols) +
                               "x" + std::to_string(f.image.rows) + ", not the intrinsics' " + std::to_string(k_.width) +
                               "x" + std::to_string(k_.height) + " 8-bit BGR (the local depth correction)");
      }
      it = images_.emplace(j, std::move(f.image)).first;
    }
    return &it->second;
  }

  // Frame j's flow points (none without the flow, or where a gap lacks a source on either side);
  // after Advance(j).
  Result<std::vector<SparseDepthPoint>> FlowPoints(int j) {
    std::vector<SparseDepthPoint> out;
    if (!flow_) return out;
    const auto t0 = Clock::now();
    const int n = static_cast<int>(fe_.source_indices.size());
    MOVEDEPTH_ASSIGN_OR_RETURN(const cv::Mat* ref, Image(j));
    for (int g = fo_.gap; g <= fo_.max_gap; ++g) {
      if (j - g < 0 || j + g >= n) continue;  // both sources needed (max_disagreement)
      std::vector<SparseDepthPoint> sides[2];
      for (const int s : {j - g, j + g}) {
        const int key = std::min(j, s);
        auto it = flows_.find({key, g});
        if (it == flows_.end()) {
          MOVEDEPTH_ASSIGN_OR_RETURN(const cv::Mat* a, Image(key));
          MOVEDEPTH_ASSIGN_OR_RETURN(const cv::Mat* b, Image(key + g));
          MOVEDEPTH_ASSIGN_OR_RETURN(FlowPair pair, ComputeFlowPair(*a, *b));
          it = flows_.emplace(std::make_pair(key, g), std::move(pair)).first;
        }
        const cv::Mat& ref_to_src = j == key ? it->second.a_to_b : it->second.b_to_a;
        const cv::Mat& src_to_ref = j == key ? it->second.b_to_a : it->second.a_to_b;
        const Pose3 src_from_ref = Poses(fe_)[s].inverse() * Poses(fe_)[j];
        FlowDepthStats st;
        MOVEDEPTH_ASSIGN_OR_RETURN(sides[s > j], FlowDepthPoints(*ref, ref_to_src, src_to_ref, k_, src_from_ref, fo_, &st));
        candidates_ += st.candidates;
      }
      const std::vector<SparseDepthPoint> both = AgreeingFlowPoints(sides[0], sides[1], fo_);
      out.insert(out.end(), both.begin(), both.end());
    }
    total_ += static_cast<int64_t>(out.size());
    frames_ += !out.empty();
    seconds_ += Seconds(t0);
    return out;
  }

  // summary.json's figures (`dropped`: points the caller dropped) and the log's line.
  nlohmann::json Json(int64_t dropped) const {
    return {{"gap", fo_.gap},      {"max_gap", fo_.max_gap},    {"frames", frames_}, {"points", total_},
            {"candidates", candidates_}, {"seconds", seconds_}, {"dropped_far_from_depth", dropped}};
  }
  std::string Line(int64_t dropped) const {
    char line[240];
    std::snprintf(line, sizeof(line),
                  "%lld points in %d frames (%lld pixel tries, one per pixel and source; gaps %d..%d), %.1f s; %lld "
                  "dropped as farther than %g in |log| from the depth",
                  static_cast<long long>(total_), frames_, static_cast<long long>(candidates_), fo_.gap, fo_.max_gap,
                  seconds_, static_cast<long long>(dropped), fo_.max_log_ratio_to_depth);
    return line;
  }

 private:
  const Inputs& in_;
  const FrontEndResult& fe_;
  const FlowDepthOptions& fo_;
  const bool flow_;
  const Intrinsics k_;
  const int window_;
  std::map<int, cv::Mat> images_;
  std::map<std::pair<int, int>, FlowPair> flows_;  // key (t, g): the pair (t, t + g)
  int frames_ = 0;                                 // frames with at least one point
  int64_t total_ = 0, candidates_ = 0;
  double seconds_ = 0;
};

// The adaptation pre-pass's flow points (adapt.flow_points_weight): each kept frame's points from
// `pre`'s poses, kept within fo.max_log_ratio_to_depth in |log| of the base model's depth
// (pre.small_depth_m) after the video's median ratio is divided out, appended to per_kept_frame
// marked multi_view_only.
Status AddFlowPoints(const Inputs& in, const FrontEndResult& pre, const FlowDepthOptions& fo, spdlog::logger& log,
                     SparseDepthFrames& per_kept_frame) {
  CorrectionFrames frames(in, pre, fo, /*flow=*/true);
  const int n = static_cast<int>(std::min(pre.small_depth_m.size(), per_kept_frame.size()));
  std::vector<std::vector<SparseDepthPoint>> points(n);
  std::vector<std::vector<float>> log_ratio(n);
  std::vector<float> all;
  for (int j = 0; j < n; ++j) {
    frames.Advance(j);
    Result<std::vector<SparseDepthPoint>> p = frames.FlowPoints(j);
    if (!p.ok()) return p.status().WithContext("the adaptation pre-pass's flow points (adapt.flow_points_weight)");
    points[j] = std::move(p).value();
    const cv::Mat& d = pre.small_depth_m[j];
    for (const SparseDepthPoint& q : points[j]) {
      const int u = std::clamp(static_cast<int>(q.u / 4), 0, d.cols - 1);
      const int v = std::clamp(static_cast<int>(q.v / 4), 0, d.rows - 1);
      const float di = d.at<float>(v, u);
      log_ratio[j].push_back(di > 0 ? std::log(q.depth_m / di) : std::numeric_limits<float>::quiet_NaN());
      if (std::isfinite(log_ratio[j].back())) all.push_back(log_ratio[j].back());
    }
  }
  float median = 0;
  if (!all.empty()) {
    std::nth_element(all.begin(), all.begin() + all.size() / 2, all.end());
    median = all[all.size() / 2];
  }
  int64_t kept = 0, total = 0;
  for (int j = 0; j < n; ++j) {
    total += static_cast<int64_t>(points[j].size());
    for (size_t i = 0; i < points[j].size(); ++i) {
      if (!(std::abs(log_ratio[j][i] - median) <= fo.max_log_ratio_to_depth)) continue;
      SparseDepthPoint q = points[j][i];
      q.multi_view_only = true;
      per_kept_frame[j].push_back(q);
      ++kept;
    }
  }
  log.info("adaptation pre-pass, optical flow: {}; {} kept (the video's median flow / base depth ratio {:.3f})",
           frames.Line(total - kept), kept, std::exp(median));
  return Status::Ok();
}

}  // namespace

nlohmann::json AdaptReportToJson(const AdaptReport& r, const AdaptFiles& files) {
  nlohmann::json j = {{"adapted", r.adapted}, {"skipped_reason", r.skipped_reason}, {"rolled_back", r.rolled_back},
                      {"rollback_reason", r.rollback_reason}, {"steps", r.steps}, {"best_step", r.best_step},
                      {"seconds", r.seconds}, {"train_seconds", r.train_seconds},
                      {"seconds_per_step", r.steps > 0 ? r.train_seconds / r.steps : 0.0}, {"frames", r.frames},
                      {"train_samples", r.train_samples}, {"held_out_samples", r.held_out_samples},
                      {"sparse_depth_points", r.sparse_depth_points}, {"sparse_depth_frames", r.sparse_depth_frames},
                      {"sparse_depth_supervised", r.sparse_depth_supervised},
                      {"flow_points", r.flow_points}, {"flow_points_frames", r.flow_points_frames},
                      {"flow_points_supervised", r.flow_points_supervised},
                      {"geometric_source_frames", r.geometric_source_frames},
                      {"pose_supervised_frames", r.pose_supervised_frames},
                      {"track_rejected_checks", r.track_rejected_checks},
                      {"speed_coverage", r.speed_coverage}, {"velocity_supervised", r.velocity_supervised},
                      {"metres_per_unit", r.metres_per_unit},
                      {"held_out_before", HeldOutJson(r.before)}, {"held_out_after", HeldOutJson(r.after)},
                      {"depth_scale_change", r.depth_scale_change},
                      {"translation_scale_change", r.translation_scale_change}, {"notes", r.notes}};
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& [step, loss] : r.held_out_curve) curve.push_back({{"step", step}, {"loss", loss}});
  j["held_out_curve"] = curve;
  if (!r.held_out_average_curve.empty()) {
    nlohmann::json avg = nlohmann::json::array();
    for (const auto& [step, loss] : r.held_out_average_curve) avg.push_back({{"step", step}, {"loss", loss}});
    j["held_out_average_curve"] = avg;
    j["best_is_average"] = r.best_is_average;
  }
  if (r.skipped_reason.empty()) j["files"] = {{"checkpoint", files.checkpoint}, {"log", files.log_csv}, {"loss_curve", files.loss_curve}};
  return j;
}

Result<SparseDepthFrames> TriangulateForAdaptation(Inputs& in, const ReconstructConfig& config, bool progress,
                                                   spdlog::logger& log, std::vector<std::optional<Pose3>>* poses) {
  if (!config.geometry) {
    const AdaptOptions& a = config.adapt_options;
    const std::string m =
        "adapt.sparse_depth_weight, adapt.pose_weight, adapt.flow_points_weight, adapt.geometric_source_pose and "
        "adapt.track_check need geometry.enabled (the feature tracks and the pre-pass's trajectory)";
    if (a.sparse_depth_weight > 0 || a.pose_weight > 0 || a.flow_points_weight > 0 || a.geometric_source_pose) {
      log.warn("{}: all off", m);
    } else {
      log.info("{}: the track check is off", m);
    }
    return SparseDepthFrames();
  }
  const auto t0 = std::chrono::steady_clock::now();
  ReconstructConfig pre_config = config;  // the pre-pass's own corner budget
  if (config.adapt_options.pre_pass_max_features > 0) {
    pre_config.geometry_options.max_features = config.adapt_options.pre_pass_max_features;
  }
  log.info("adaptation pre-pass: poses and feature tracks with the base model ({} corners a frame)",
           pre_config.geometry_options.max_features);
  SparseDepthFrames per_kept_frame;
  const bool flow = config.adapt_options.flow_points_weight > 0;
  MOVEDEPTH_ASSIGN_OR_RETURN(FrontEndResult pre, RunFrontEnd(in, pre_config, /*layout=*/nullptr, progress, log,
                                                             &per_kept_frame, /*keep_small_depth=*/flow));
  if (flow) MOVEDEPTH_RETURN_IF_ERROR(AddFlowPoints(in, pre, config.flow_depth, log, per_kept_frame));
  SparseDepthFrames sparse(in.end - in.first);
  if (poses) {
    poses->assign(sparse.size(), std::nullopt);
    const std::vector<Pose3>& trajectory = pre.odometry.track.world_from_cam;
    for (size_t j = 0; j < pre.source_indices.size() && j < trajectory.size(); ++j) {
      const int f = pre.source_indices[j] - in.first;
      if (f >= 0 && f < static_cast<int>(poses->size())) (*poses)[f] = trajectory[j];
    }
  }
  size_t points = 0, frames = 0;
  for (size_t j = 0; j < pre.source_indices.size() && j < per_kept_frame.size(); ++j) {
    const int f = pre.source_indices[j] - in.first;
    if (f < 0 || f >= static_cast<int>(sparse.size())) continue;
    sparse[f] = std::move(per_kept_frame[j]);
    const size_t tracks = std::count_if(sparse[f].begin(), sparse[f].end(),
                                        [](const SparseDepthPoint& q) { return !q.multi_view_only; });
    points += tracks;
    frames += tracks > 0;
  }
  log.info("adaptation pre-pass: {} triangulated points in {} of {} frames ({:.1f} s)", points, frames, sparse.size(),
           std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return sparse;
}

Result<nlohmann::json> AdaptToInput(Inputs& in, const std::string& model_path, const ReconstructConfig& config,
                                    const AdaptFiles& files, bool progress, spdlog::logger& log) {
  AdaptOptions ao = config.adapt_options;
  ao.threads = config.threads;
  SpeedAtTime speed_at;
  if (in.speed_log) speed_at = [&](double t) { return in.speed_log->At(t); };
  SparseDepthFrames sparse;
  std::vector<std::optional<Pose3>> poses;
  if (ao.UsesPrePass()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(sparse, TriangulateForAdaptation(in, config, progress, log, &poses));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(AdaptReport rep, AdaptModel(model_path, *in.source, in.first, in.end, speed_at, ao, files,
                                                         progress, sparse.empty() ? nullptr : &sparse,
                                                         poses.empty() ? nullptr : &poses));
  if (!rep.skipped_reason.empty()) {
    log.warn("adaptation skipped: {}; reconstructing with the base model", rep.skipped_reason);
  } else if (rep.rolled_back) {
    log.warn("adaptation rolled back: {}", rep.rollback_reason);
  } else {
    log.info("adapted in {} steps ({:.1f} s): held-out loss {:.4f} -> {:.4f} (kept step {}{})", rep.steps, rep.seconds,
             rep.before.loss, rep.after.loss, rep.best_step, rep.best_is_average ? ", the weights' moving average" : "");
    if (rep.before.track_error_fused && rep.after.track_error_fused) {
      log.info("held-out tracks ({} points): fused depth error {:.4f} -> {:.4f}", rep.after.track_points,
               *rep.before.track_error_fused, *rep.after.track_error_fused);
    }
    EstimatorOptions eo;
    eo.threads = config.threads;
    MOVEDEPTH_ASSIGN_OR_RETURN(in.estimator, DepthEstimator::Load(files.checkpoint, eo));
  }
  for (const std::string& n : rep.notes) log.warn("adaptation: {}", n);
  return AdaptReportToJson(rep, files);
}

Result<FrontEndResult> RunFrontEnd(Inputs& in, const ReconstructConfig& config, const ReconstructLayout* layout,
                                   bool progress_on, spdlog::logger& log, SparseDepthFrames* sparse_depth,
                                   bool keep_small_depth) {
  OdometryOptions oo = config.odometry;
  // One constant: the metres per network unit before any estimate is the profile's own.
  oo.fallback_metres_per_unit = in.estimator->profile().velocity_ratio;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<MetricOdometry> odometry, MetricOdometry::Create(oo));
  const GeometricRefinement* geometry = nullptr;
  if (config.geometry) {
    auto g = std::make_unique<GeometricRefinement>(config.geometry_options);
    geometry = g.get();
    odometry->AddRefinement(std::move(g));
  }
  FrameSource& source = *in.source;
  const Intrinsics k = source.intrinsics();
  Progress progress("depth", in.end - in.first);
  progress.set_enabled(progress_on);
  FrontEndResult fe;
  const int64_t reused_before = in.estimator->reused_source_features();  // a pre-pass may have counted some
  std::optional<Frame> prev, prev2;
  for (int i = in.first; i < in.end; ++i) {
    Result<Frame> fr = source.Read(i);
    if (!fr.ok()) {
      if (fr.status().code() == StatusCode::kOutOfRange) {
        // The input ended before the count it announced (a video container's frame count): a few
        // frames short is a count that was rounded; more is a decode failure or a truncated file.
        const int missing = in.end - i, tolerance = std::max(2, (in.end - in.first) / 100);
        if (missing > tolerance) {
          const std::string m = source.path() + ": the input ended at frame " + std::to_string(i) + " but announced " +
                                std::to_string(in.end) + " frames (decoding failed or the file is truncated)";
          if (config.input.on_bad_frame == BadFramePolicy::kStop) {
            return InvalidArgument(m + "; input.on_bad_frame = skip keeps the " + std::to_string(i - in.first) +
                                   " frames read");
          }
          log.warn("{}; {} frames missing", m, missing);
          fe.skipped.push_back({{"index", i}, {"count", missing}, {"error", m}});
        }
        break;
      }
      if (config.input.on_bad_frame == BadFramePolicy::kStop) return fr.status().WithContext("input.on_bad_frame = stop");
      log.warn("skipping bad frame: {}", fr.status().message());
      fe.skipped.push_back({{"index", i}, {"error", fr.status().message()}});
      continue;
    }
    Frame& f = *fr;
    if (in.speed_log) f.speed_mps = in.speed_log->At(f.timestamp_s);  // the user's log replaces the input's
    EstimateOptions eopt;
    eopt.flip_average = config.flip_average;
    eopt.metric_translation_m = odometry->KnownTranslationM(f.timestamp_s, f.speed_mps);
    Result<DepthEstimate> r = in.estimator->Estimate(prev ? &prev->image : nullptr, f.image, k, eopt);
    if (!r.ok()) return r.status().WithContext("frame " + std::to_string(i));
    OdometryFrame obs;
    obs.timestamp_s = f.timestamp_s;
    obs.known_speed_mps = f.speed_mps;
    obs.cam_prev_from_cam_cur_units = r->cam_prev_from_cam_cur;
    obs.depth_units = in.mono_depth ? r->depth_mono : r->depth_fused;
    obs.intrinsics = k;
    obs.mean_uncertainty = cv::mean(r->uncertainty)[0];
    obs.image = f.image;
    SkipPoseQuery skip;
    if (prev2) skip = [&]() { return in.estimator->EstimatePose(prev2->image, f.image); };
    Result<OdometryFrameRecord> rec = odometry->AddFrame(obs, skip);
    if (!rec.ok()) return rec.status().WithContext("frame " + std::to_string(i));
    const int n = odometry->num_frames() - 1;
    if (geometry && config.geometry_cost_volume && prev) {
      if (std::optional<Pose3> g = geometry->PairwisePose(n)) {
        // The geometric rotation and direction at PoseNet's step length (network units).
        g->translation() *= r->cam_prev_from_cam_cur.translation().norm();
        eopt.cost_volume_prev_from_cur = *g;
        Result<DepthEstimate> again = in.estimator->Estimate(&prev->image, f.image, k, eopt);
        if (!again.ok()) return again.status().WithContext("frame " + std::to_string(i) + " (geometric cost volume)");
        r = std::move(again);
        ++fe.geometric_cost_volumes;
      }
    }
    if (layout) {
      const cv::Mat& depth = in.mono_depth ? r->depth_mono : r->depth_fused;
      MOVEDEPTH_RETURN_IF_ERROR(WriteDepthPng(layout->DepthPng(n), depth * rec->depth_metres_per_unit));
      MOVEDEPTH_RETURN_IF_ERROR(WriteUnitPng(layout->UncertaintyPng(n), r->uncertainty));
    }
    if (keep_small_depth) {
      const cv::Mat& depth = in.mono_depth ? r->depth_mono : r->depth_fused;
      cv::Mat small;
      cv::resize(depth * rec->depth_metres_per_unit, small, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
      fe.small_depth_m.push_back(std::move(small));
    }
    fe.source_indices.push_back(i);
    fe.range_half_width.push_back(r->range_half_width);
    prev2 = std::move(prev);
    prev = std::move(f);
    progress.Update(i - in.first + 1);
  }
  progress.Finish();
  if (odometry->num_frames() == 0) return InvalidArgument(source.Describe() + ": no frame could be read");
  if (odometry->num_frames() == 1) {
    log.warn("only one frame: its depth is the monocular prior alone (no multi-view depth, no motion, no metric scale "
             "from speed)");
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(fe.odometry, odometry->Finish());
  const OdometryResult& od = fe.odometry;
  if (geometry) {
    int used = 0;
    for (const GeometricFrameInfo& g : geometry->frames()) used += g.source == PoseSource::kGeometry;
    fe.geometry_seconds = geometry->tracking_seconds();
    fe.geometry_frames = used;
    std::vector<double> factors;
    for (double f : geometry->step_factors()) {
      if (f > 0) factors.push_back(f);
    }
    fe.step_from_depth_frames = static_cast<int>(factors.size());
    if (!factors.empty()) {
      std::nth_element(factors.begin(), factors.begin() + factors.size() / 2, factors.end());
      fe.step_from_depth_median_factor = factors[factors.size() / 2];
      log.info("geometry: {} steps scaled to the depth (median factor {:.3f}: PoseNet's translation x its scale was "
               "{:.0f} % {})",
               factors.size(), fe.step_from_depth_median_factor,
               100.0 * std::abs(1.0 - 1.0 / fe.step_from_depth_median_factor),
               fe.step_from_depth_median_factor > 1 ? "short" : "long");
    }
    if (sparse_depth) *sparse_depth = geometry->TriangulatedDepth(od.track.world_from_cam, config.sparse_depth_options);
    log.info("geometry: {} of {} frames posed by feature tracks ({:.1f} ms per frame)", used, geometry->frames().size(),
             1000.0 * geometry->tracking_seconds() / std::max<size_t>(1, geometry->frames().size()));
    if (config.geometry_cost_volume) {
      log.info("geometry: {} multi-view depths computed again with the geometric pose", fe.geometric_cost_volumes);
    }
    if (config.geometry_options.ba_window > 0) {
      int adjusted = 0;
      for (const GeometricFrameInfo& g : geometry->frames()) adjusted += g.bundle_adjusted;
      log.info("bundle adjustment: {} windows of {} frames accepted, {} frames adjusted ({:.1f} ms per frame)",
               geometry->bundle_adjustment_windows(), config.geometry_options.ba_window, adjusted,
               1000.0 * geometry->bundle_adjustment_seconds() / std::max<size_t>(1, geometry->frames().size()));
    }
  }
  log.info("front end: {} frames took the previous frame's multi-view features from its own step",
           in.estimator->reused_source_features() - reused_before);
  log.info("{} frames; scale from {} ({} speed, {} camera-height estimates); {} pose-graph edges ({} skip)",
           od.track.frames.size(), od.scale_source, od.speed_estimates, od.height_estimates, od.track.edges.size(),
           od.track.skip_edges);
  if (od.pose_graph) {
    log.info("pose graph: cost {:.3f} -> {:.3f}, {} iterations", od.pose_graph->initial_cost, od.pose_graph->final_cost,
             od.pose_graph->iterations);
  }
  return fe;
}


Result<nlohmann::json> CalibrateWrittenDepth(const Inputs& in, const FrontEndResult& fe, const SparseDepthFrames& tracks,
                                             const ReconstructConfig& config, const ReconstructLayout& layout,
                                             spdlog::logger& log) {
  const DepthCalibrationOptions& o = config.depth_calibration;
  const int n = static_cast<int>(fe.source_indices.size());
  std::vector<DepthCalibrationSample> samples;
  for (int j = 0; j < n && j < static_cast<int>(tracks.size()); ++j) {
    if (tracks[j].empty()) continue;
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat d, ReadDepthPng(layout.DepthPng(j)));
    AppendDepthCalibrationSamples(d, tracks[j], &samples);
  }
  const DepthCalibration fitted = FitDepthCalibration(samples, o);
  const double median_factor = fitted.median_factor;
  const DepthCalibration cal = o.curve ? fitted : DepthCalibration{};
  nlohmann::json knots = nlohmann::json::array();
  std::string curve;
  for (size_t i = 0; i < cal.knot_depth_m.size(); ++i) {
    knots.push_back({{"depth_m", cal.knot_depth_m[i]}, {"factor", cal.knot_factor[i]}, {"points", cal.knot_points[i]}});
    char k[48];
    std::snprintf(k, sizeof(k), "%s%.1f m x%.3f", i ? ", " : "", cal.knot_depth_m[i], cal.knot_factor[i]);
    curve += k;
  }
  const bool local = o.local_lambda > 0;
  nlohmann::json out = {{"points", fitted.points}, {"median_factor", median_factor}, {"keep_scale", o.keep_scale},
                        {"curve", o.curve}, {"knots", knots}, {"curve_applied", !cal.identity()},
                        {"applied", false}, {"note", o.curve ? fitted.note : "curve off"}};
  if (o.curve && cal.identity()) log.warn("depth calibration: {}", fitted.note);
  if (!cal.identity()) {
    log.info("depth calibration: {} track points, median track/depth {:.3f}; curve {}", cal.points, median_factor, curve);
  }
  if (config.flow_depth.enabled && !local) {
    log.info("depth calibration: no flow points (depth_calibration.flow needs the local correction, local_lambda > 0)");
  }
  if (cal.identity() && !local) return out;
  // keep_scale: the local ratios are divided by the video's median ratio (the curve, when applied,
  // keeps that median too), so the video's scale stays the odometry's.
  const double local_scale = o.keep_scale && fitted.points > 0 ? median_factor : 1.0;
  double sum_abs = 0, sum_changed = 0;
  int local_points = 0, local_frames = 0;
  // Without a track the video's median ratio is unknown, and the flow points (in the poses' units)
  // would move the depth's scale: keep_scale keeps them out.
  const bool flow_without_scale = o.keep_scale && fitted.points == 0;
  const bool flow = local && config.flow_depth.enabled && !flow_without_scale;
  if (local && config.flow_depth.enabled && flow_without_scale) {
    log.warn("depth calibration: no flow points (no track gives the video's median depth ratio, and keep_scale holds "
             "the scale)");
  }
  CorrectionFrames frames(in, fe, config.flow_depth, flow);
  int64_t flow_dropped = 0;  // flow points farther from the depth than flow_max_log_ratio_to_depth
  for (int j = 0; j < n; ++j) {
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat d, ReadDepthPng(layout.DepthPng(j)));
    if (!cal.identity()) cal.ApplyInPlace(d);
    std::vector<SparseDepthPoint> points = j < static_cast<int>(tracks.size()) ? tracks[j] : std::vector<SparseDepthPoint>{};
    frames.Advance(j);
    MOVEDEPTH_ASSIGN_OR_RETURN(const std::vector<SparseDepthPoint> flow_points, frames.FlowPoints(j));
    const double bound = config.flow_depth.max_log_ratio_to_depth;
    for (const SparseDepthPoint& q : flow_points) {
      const int u = static_cast<int>(std::lround(q.u)), v = static_cast<int>(std::lround(q.v));
      const float di = u >= 0 && v >= 0 && u < d.cols && v < d.rows ? d.at<float>(v, u) : 0.f;
      if (di > 0 && std::abs(std::log(q.depth_m / (di * local_scale))) <= bound) {
        points.push_back(q);
      } else {
        ++flow_dropped;
      }
    }
    if (local && !points.empty()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(const cv::Mat* image, frames.Image(j));
      if (image->size() != d.size()) {
        return InvalidArgument(layout.DepthPng(j) + ": depth " + std::to_string(d.cols) + "x" + std::to_string(d.rows) +
                               " but frame " + std::to_string(fe.source_indices[j]) + " is " +
                               std::to_string(image->cols) + "x" + std::to_string(image->rows) +
                               " (the local depth correction needs both at the input's size)");
      }
      const LocalCorrectionStats st = ApplyLocalCorrection(*image, points, local_scale, o, &d);
      local_points += st.points;
      local_frames += st.points > 0;
      sum_abs += st.mean_abs_log;
      sum_changed += st.changed_share;
    }
    MOVEDEPTH_RETURN_IF_ERROR(WriteDepthPng(layout.DepthPng(j), d));
  }
  out["applied"] = !cal.identity() || local_frames > 0;
  if (local) {
    out["local"] = {{"lambda", o.local_lambda}, {"sigma_color", o.local_sigma_color}, {"frames", local_frames},
                    {"points", local_points}, {"scale_divided", local_scale},
                    {"mean_abs_log_correction", local_frames ? sum_abs / local_frames : 0.0},
                    {"changed_over_5_percent_share", local_frames ? sum_changed / local_frames : 0.0}};
    if (flow) {
      out["local"]["flow"] = frames.Json(flow_dropped);
      log.info("depth calibration, flow: {}", frames.Line(flow_dropped));
    }
    log.info("depth calibration, local: {} frames, {} points, mean |log correction| {:.4f}, {:.1f} % of pixels changed > 5 %",
             local_frames, local_points, local_frames ? sum_abs / local_frames : 0.0,
             local_frames ? 100.0 * sum_changed / local_frames : 0.0);
  }
  return out;
}

double OutputFps(const FrontEndResult& fe) {
  const auto& fr = fe.odometry.track.frames;
  const size_t n = fr.size();
  return n > 1 && fr.back().timestamp_s > fr.front().timestamp_s ? (n - 1) / (fr.back().timestamp_s - fr.front().timestamp_s)
                                                                 : 10.0;
}

Status WriteTrajectory(const FrontEndResult& fe, const ReconstructLayout& layout) {
  const auto& frames = fe.odometry.track.frames;
  const auto& w = Poses(fe);
  std::string csv =
      "# movedepth reconstruct: one row per frame. speeds m/s; metres_per_unit = motion scale (PoseNet translation;\n"
      "# x the factor in pose_note where geometry.step_from_depth took the step from the depth);\n"
      "# height_metres_per_unit = camera-height scale (0: none yet); depth_metres_per_unit = the written depth's scale;\n"
      "# known_speed_mps empty where the input has none; velocity_mps from the written trajectory (after the pose graph);\n"
      "# scale_source: speed | camera_height (this frame's own estimate) | running (earlier frames') | fallback\n"
      "frame,source_index,timestamp_s,known_speed_mps,front_end_speed_mps,velocity_mps,metres_per_unit,static,"
      "mean_uncertainty,range_half_width,scale_source,height_metres_per_unit,depth_metres_per_unit,pose_source,"
      "pose_inliers,pose_note\n";
  std::vector<TimedPose> timed;
  for (size_t j = 0; j < frames.size(); ++j) {
    const OdometryFrameRecord& rec = frames[j];
    const double dt = j > 0 ? rec.timestamp_s - frames[j - 1].timestamp_s : 0.0;
    const double v = dt > 0 ? (w[j].translation() - w[j - 1].translation()).norm() / dt : 0.0;
    char row[420];
    std::snprintf(row, sizeof(row), "%zu,%d,%.6f,%s,%.4f,%.4f,%.6g,%d,%.4f,%.4f,%s,%.6g,%.6g,%s,%d,", j,
                  fe.source_indices[j], rec.timestamp_s,
                  rec.known_speed_mps ? std::to_string(*rec.known_speed_mps).c_str() : "", rec.front_end_speed_mps, v,
                  rec.metres_per_unit, rec.is_static ? 1 : 0, rec.mean_uncertainty, fe.range_half_width[j],
                  FrameScaleSourceName(rec.scale_source), rec.height_metres_per_unit, rec.depth_metres_per_unit,
                  rec.pose_source.c_str(), rec.pose_inliers);
    std::string note = rec.pose_note;
    std::replace(note.begin(), note.end(), ',', ';');
    csv += row + note + "\n";
    timed.push_back({rec.timestamp_s, w[j]});
  }
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(layout.FramesCsv(), csv));
  MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(layout.TrajectoryKitti(), w));
  return WriteTumTrajectory(layout.TrajectoryTum(), timed,
                            "movedepth reconstruct: world_from_cam of every frame\nunits: seconds, metres; world = the camera "
                            "at the first frame (x right, y down, z forward)\nformat: timestamp tx ty tz qx qy qz qw "
                            "(Hamilton, x y z w)\nscale source: " + fe.odometry.scale_source);
}

Result<MapOutcome> FuseMap(Inputs& in, const FrontEndResult& fe, const ReconstructConfig& config,
                           const ReconstructLayout& layout, spdlog::logger& log) {
  FusionOptions fo = config.fusion;
  fo.threads = config.threads;
  fo.spill_dir = layout.dir();  // finished map tiles wait on disk (removed when fusion ends)
  MapFuser fuser(fo);
  const Intrinsics k = in.source->intrinsics();
  const double fps = OutputFps(fe);
  std::unique_ptr<Mp4Writer> depth_video;
  double read_s = 0, add_s = 0, video_s = 0, check_s = 0;
  // Depth maps of the consistency window, read once each: frame index -> metres.
  ConsistencyOptions co = config.consistency;
  co.pixel_stride = fo.pixel_stride;  // the pixels fusion reads
  co.threads = config.threads;
  const int n_frames = static_cast<int>(fe.source_indices.size());
  std::map<int, cv::Mat> depth_window;
  auto depth_of = [&](int j) -> Result<const cv::Mat*> {
    auto it = depth_window.find(j);
    if (it == depth_window.end()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat d, ReadDepthPng(layout.DepthPng(j)));
      it = depth_window.emplace(j, std::move(d)).first;
    }
    return &it->second;
  };
  ConsistencyCounts counts;
  for (size_t j = 0; j < fe.source_indices.size(); ++j) {
    const int jj = static_cast<int>(j);
    auto t = Clock::now();
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, in.source->Read(fe.source_indices[j]));
    while (!depth_window.empty() && depth_window.begin()->first < jj - co.window) depth_window.erase(depth_window.begin());
    MOVEDEPTH_ASSIGN_OR_RETURN(const cv::Mat* dp, depth_of(jj));
    cv::Mat d = co.window > 0 ? dp->clone() : *dp;  // the check clears pixels of its own copy
    std::vector<DepthView> views;
    for (int o = -co.window; o <= co.window; ++o) {
      if (o == 0 || jj + o < 0 || jj + o >= n_frames) continue;
      MOVEDEPTH_ASSIGN_OR_RETURN(const cv::Mat* nd, depth_of(jj + o));
      views.push_back({nd, Poses(fe)[j + o]});
    }
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat u, ReadUnitPng(layout.UncertaintyPng(jj)));
    read_s += Seconds(t);
    t = Clock::now();
    if (co.window > 0) {
      ConsistencyCounts frame_counts;
      MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat ok, GeometricConsistencyMask(d, Poses(fe)[j], views, k, co, &frame_counts));
      counts.checked += frame_counts.checked;
      counts.kept += frame_counts.kept;
      d.setTo(0, ok == 0);
    }
    check_s += Seconds(t);
    t = Clock::now();
    MOVEDEPTH_RETURN_IF_ERROR(fuser.AddFrame(d, u, f.image, k, Poses(fe)[j]));
    add_s += Seconds(t);
    t = Clock::now();
    if (config.render.depth_video) {
      const cv::Mat panel = SideBySide({f.image, ColorizeDepth(*dp), ColorizeScalar(u, 0.0, 1.0)}, config.render.video_height);
      if (!depth_video) {
        MOVEDEPTH_ASSIGN_OR_RETURN(depth_video, Mp4Writer::Open(layout.DepthVideo(), fps, panel.size()));
      }
      MOVEDEPTH_RETURN_IF_ERROR(depth_video->Write(panel));
    }
    video_s += Seconds(t);
  }
  if (depth_video) MOVEDEPTH_RETURN_IF_ERROR(depth_video->Close());
  const auto tf = Clock::now();
  // The map streams from the fuser's tile files into PLY and PCD; only a thinned copy (at most
  // the fly-through's point budget) stays in memory for the rendering.
  MapOutcome out;
  out.consistency = counts;
  if (co.window > 0) {
    log.info("consistency: {} of {} depth pixels ({:.1f} %) agree with at least {} of the {} frames on each side",
             counts.kept, counts.checked, counts.checked ? 100.0 * counts.kept / counts.checked : 0.0, co.min_views,
             co.window);
    if (counts.checked > 0 && counts.kept * 100 < counts.checked) {
      log.warn("consistency: under 1 % of the depth agrees across frames, so the map is (nearly) empty; the "
               "depth or the poses are unreliable here (mapping.consistency_window=0 fuses every pixel)");
    }
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(out.summary, fuser.FinalizeToFiles({layout.MapPly(), layout.MapPcd()}, &out.sample,
                                                                config.render.flythrough_video.max_points));
  const double finalize_s = Seconds(tf);
  const MapSummary& ms = out.summary;
  out.breakdown = {{"read_frames_and_depth", read_s}, {"consistency_check", check_s}, {"fuse_frames", add_s}, {"depth_video", video_s},
                   {"finalize", finalize_s}, {"outlier_statistics", ms.outlier_seconds},
                   {"filter_and_write_ply_pcd", ms.write_seconds}};
  log.info("fusion: read {:.1f} s, fuse {:.1f} s, depth video {:.1f} s, finalize {:.1f} s (outlier statistics {:.1f} s, "
           "filter + PLY/PCD {:.1f} s)", read_s, add_s, video_s, finalize_s, ms.outlier_seconds, ms.write_seconds);
  log.info("map: {} points ({} outliers removed, {} tiles, largest {} points)", ms.points, ms.outliers_removed, ms.tiles,
           ms.largest_tile_points);
  return out;
}

Status RenderFlythrough(const MapOutcome& map, const FrontEndResult& fe, const ReconstructConfig& config,
                        const ReconstructLayout& layout) {
  if (!config.render.flythrough || map.sample.empty()) return Status::Ok();
  const MapVideoOptions& mv = config.render.flythrough_video;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<Mp4Writer> video,
                             Mp4Writer::Open(layout.FlythroughVideo(), OutputFps(fe), cv::Size(mv.width & ~1, mv.height & ~1)));
  MOVEDEPTH_RETURN_IF_ERROR(
      RenderMapVideo(map.sample, Poses(fe), mv, [&](int, const cv::Mat& img) { return video->Write(img); }));
  return video->Close();
}

nlohmann::json TrajectoryError(const Inputs& in, const FrontEndResult& fe, spdlog::logger& log) {
  const std::vector<Pose3>& est = Poses(fe);
  std::vector<Pose3> gt;
  for (int idx : fe.source_indices) {
    if (auto p = in.source->GroundTruthWorldFromCam(idx)) gt.push_back(*p);
  }
  if (gt.size() != est.size() || est.size() < 3) return nullptr;
  const Pose3 g0 = gt.front().inverse();  // ground truth relative to the first kept frame, like ours
  for (Pose3& p : gt) p = g0 * p;
  auto none = ComputeAte(est, gt, AlignmentKind::kNone);
  auto se3 = ComputeAte(est, gt, AlignmentKind::kSE3);
  auto sim3 = ComputeAte(est, gt, AlignmentKind::kSim3);
  if (!none.ok() || !se3.ok() || !sim3.ok()) return nullptr;
  log.info("trajectory vs ground truth: ATE {:.3f} m (no alignment), {:.3f} m (SE3), scale {:.3f}", none->rmse_m,
           se3->rmse_m, sim3->gt_from_est.scale);
  return {{"ate_rmse_m_no_alignment", none->rmse_m}, {"ate_rmse_m_se3", se3->rmse_m},
          {"ate_rmse_m_sim3", sim3->rmse_m}, {"sim3_scale", sim3->gt_from_est.scale},
          {"scale_error", sim3->gt_from_est.scale - 1.0}, {"gt_distance_m", PathLengthM(gt)}};
}

}  // namespace movedepth::reconstruct
