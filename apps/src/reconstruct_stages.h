// Internal: the stages of `movedepth reconstruct`, each one call from RunReconstruct.
//
//   OpenInputs        input frames, network, speed log (before the output folder is touched)
//   RunFrontEnd       MOVEDepth per frame -> MetricOdometry; metric depth/U PNGs streamed to disk
//   WriteTrajectory   frames.csv, trajectory_kitti.txt, trajectory_tum.txt
//   FuseMap           PNGs read back, fused with the optimised poses; depth video in the same pass
//   RenderFlythrough  the map sample rendered along the trajectory
//   TrajectoryError   ATE against the input's ground truth where it has one
#pragma once

#include <spdlog/spdlog.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_layout.h"
#include "movedepth/apps/reconstruct_config.h"
#include "movedepth/net/adaptation.h"
#include "movedepth/net/depth_estimator.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/mapping/consistency.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/odometry.h"
#include "movedepth/mapping/scale.h"

namespace movedepth::reconstruct {

struct Inputs {
  std::unique_ptr<FrameSource> source;
  std::unique_ptr<DepthEstimator> estimator;
  std::optional<SpeedLog> speed_log;
  int first = 0, end = 0;  // source frame range [first, end)
  // The depth the front end writes and maps is the monocular one (network.depth_output: mono);
  // false = the fused depth.
  bool mono_depth = false;
};

// Per-stage wall time, in the order the stages ran (summary.json "stages").
class StageTimes {
 public:
  void Add(const std::string& name, double seconds, nlohmann::json breakdown = nullptr);
  const nlohmann::json& json() const { return stages_; }
  std::string Table(double total_s, int frames, int threads) const;

 private:
  nlohmann::json stages_ = nlohmann::json::array();
};

struct FrontEndResult {
  OdometryResult odometry;          // metric, pose-graph smoothed trajectory and per-frame records
  std::vector<int> source_indices;  // input index of every kept frame
  std::vector<double> range_half_width;
  nlohmann::json skipped = nlohmann::json::array();  // {index, error} of skipped bad frames
  double geometry_seconds = 0;  // feature tracking + two-view geometry (0 when off)
  int geometry_frames = 0;      // frames whose pose came from geometry
  // geometry.step_from_depth: frames whose step it scaled, and the median factor (0: none)
  int step_from_depth_frames = 0;
  double step_from_depth_median_factor = 0;
  int geometric_cost_volumes = 0;  // frames whose multi-view depth used the geometric pose
  // With RunFrontEnd's keep_small_depth: each kept frame's written depth (metres, CV_32F) at a
  // quarter of the input size; else empty.
  std::vector<cv::Mat> small_depth_m;
};

struct MapOutcome {
  MapSummary summary;
  std::vector<MapPoint> sample;  // thinned copy of the map for the fly-through
  nlohmann::json breakdown;
  ConsistencyCounts consistency;  // depth pixels the check saw and kept (both 0 when it is off)
};

Result<ReconstructConfig> EffectiveConfig(const ReconstructOptions& options);
Result<Inputs> OpenInputs(const ReconstructOptions& options, const ReconstructConfig& config);
// Fine-tunes the input's model on its frames into layout.AdaptedModel() (config.adapt_options)
// and, unless skipped or rolled back, replaces in.estimator with the adapted model. Returns the
// report for summary.json ("adaptation").
// The pre-pass of adapt.sparse_depth_weight and adapt.track_check: the front end with the input's (base) model, writing
// nothing; its trajectory triangulates the feature tracks. With adapt.flow_points_weight > 0 each list also holds
// the frame's optical-flow points (SparseDepthPoint::multi_view_only). One list per input frame [first, end)
// (empty where none, and all empty without geometry, with a warning). With `poses`, also the
// pre-pass's world_from_cam per input frame (metres; nullopt where none; empty without geometry).
Result<SparseDepthFrames> TriangulateForAdaptation(Inputs& in, const ReconstructConfig& config, bool progress,
                                                   spdlog::logger& log,
                                                   std::vector<std::optional<Pose3>>* poses = nullptr);
nlohmann::json AdaptReportToJson(const AdaptReport& report, const AdaptFiles& files);
Result<nlohmann::json> AdaptToInput(Inputs& in, const std::string& model_path, const ReconstructConfig& config,
                                    const AdaptFiles& files, bool progress, spdlog::logger& log);
// The depth and U PNGs go into `layout`; with nullptr nothing is written (a pre-pass that only
// wants the poses and the triangulated tracks). With `sparse_depth`, it receives per kept frame the
// feature tracks triangulated with the final poses (config.sparse_depth_options; empty lists
// without geometry). `keep_small_depth` fills FrontEndResult::small_depth_m.
Result<FrontEndResult> RunFrontEnd(Inputs& in, const ReconstructConfig& config, const ReconstructLayout* layout,
                                   bool progress, spdlog::logger& log, SparseDepthFrames* sparse_depth = nullptr,
                                   bool keep_small_depth = false);
// depth_calibration: fits one correction curve of the written depth (layout's depth PNGs) to
// `tracks` (per kept frame, RunFrontEnd's sparse_depth) and rewrites every depth PNG with it
// (atomically, each). Returns summary.json's "depth_calibration": points, knots, the factor's
// median, `curve_applied`, `applied` (the curve or the local correction changed the depth), a note
// where the curve is the identity (too few points).
// With depth_calibration.local_lambda > 0 each frame is then corrected locally by its own points
// (its image read again from `in.source`), and "local" reports what that did; with
// depth_calibration.flow its optical-flow points (mapping/flow_depth.h, computed frame by frame)
// join its tracks there, and "local.flow" reports them.
Result<nlohmann::json> CalibrateWrittenDepth(const Inputs& in, const FrontEndResult& fe, const SparseDepthFrames& tracks,
                                             const ReconstructConfig& config, const ReconstructLayout& layout,
                                             spdlog::logger& log);
Status WriteTrajectory(const FrontEndResult& fe, const ReconstructLayout& layout);
Result<MapOutcome> FuseMap(Inputs& in, const FrontEndResult& fe, const ReconstructConfig& config,
                           const ReconstructLayout& layout, spdlog::logger& log);
Status RenderFlythrough(const MapOutcome& map, const FrontEndResult& fe, const ReconstructConfig& config,
                        const ReconstructLayout& layout);
nlohmann::json TrajectoryError(const Inputs& in, const FrontEndResult& fe, spdlog::logger& log);
// Frames per second of the output videos (from the timestamps; 10 if they do not tell).
double OutputFps(const FrontEndResult& fe);

}  // namespace movedepth::reconstruct
