// Adaptation of a trained model to one input video: self-supervised fine-tuning on the video's own
// frames (the training losses and data path of training.h), with a velocity-supervision term where
// the speed is known, held-out frames that guard against making the model worse, and a report of
// what the adaptation did to the metric scale.
//
// Safety: the base checkpoint is only read. Every k-th frame triplet is held out (never trained
// on); its photometric loss (mono + MVS + fused terms, no augmentation, BatchNorm in eval mode) is
// measured for the base model and every `validate_every` steps, and the weights with the lowest
// held-out photometric loss are the result (the base weights when nothing beat them: `rolled_back`).
// Metric scale: where the speed is known, the velocity term starts after `velocity_start` of the
// steps, holding PoseNet's |t| x s to v dt with s the model's own metres per unit at that step. Inputs that cannot teach anything (fewer than 3 frames, a static video, a speed
// log that covers only part of the frames) are skipped with a reason rather than trained on.
// The adapted checkpoint, the log and the loss curve are written atomically at the end: an
// interrupted run leaves none of them.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "movedepth/core/adapt_options.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/sparse_depth.h"
#include "movedepth/core/status.h"

namespace movedepth {

// The speed (m/s) at a frame's timestamp, nullopt where unknown; empty = the frames' own speed.
using SpeedAtTime = std::function<std::optional<double>(double timestamp_s)>;

struct AdaptFiles {
  std::string checkpoint;  // the adapted model (inference checkpoint, float32)
  std::string log_csv;     // step, loss terms, held-out loss
  std::string loss_curve;  // PNG of the training loss
};

// Held-out figures of one model (medians over the held-out triplets).
struct HeldOutFigures {
  double loss = 0;            // the objective at that point (photometric + velocity term once it is on)
  double photometric = 0;     // mono + mvs + fuse terms only: what chooses the kept weights
  double depth_median = 0;    // median fused depth (network units)
  double translation = 0;     // median |t| of PoseNet (network units)
  // Where the speed is known: per triplet, metres per unit = v dt / |t|; their median and spread
  // (median absolute deviation / median: how well PoseNet's translation follows the speed).
  std::optional<double> metres_per_unit, metres_per_unit_spread;
  // Mean | metres_per_unit(report) x |t| - v dt | (m): PoseNet's translation error against the speed.
  std::optional<double> velocity_error_m;
  // Where triangulated points (AdaptModel's sparse_depth) fall in held-out frames: how the depth
  // agrees with them, which the photometric loss does not see. Per frame the scale-invariant
  // log-depth L1 over its points (0.05: about 5 % relative error once the frame's scale is
  // best); the mean over the frames with at least 3 points, of the fused and of the mono depth.
  std::optional<double> track_error_fused, track_error_mono;
  int track_points = 0;  // points in the held-out frames
  // With metres_per_unit: the fused depth in metres (x metres_per_unit) against the points (metres
  // when the trajectory was speed-scaled), median over the frames of exp(mean log ratio); 1 =
  // the depth's metric scale agrees with the tracks'.
  std::optional<double> track_scale;
};

struct AdaptReport {
  bool adapted = false;          // true: the checkpoint holds weights that beat the base on held-out frames
  std::string skipped_reason;    // non-empty: nothing was trained (and nothing written)
  bool rolled_back = false;      // trained, but the base weights stayed best (the checkpoint = base)
  std::string rollback_reason;
  int steps = 0;                 // steps run
  int best_step = 0;             // step of the kept weights (0 = base)
  bool best_is_average = false;  // the kept weights are the moving average at best_step (ema_decay)
  double seconds = 0;            // the whole adaptation (decoding included)
  double train_seconds = 0;      // the optimisation loop alone
  int frames = 0, train_samples = 0, held_out_samples = 0;
  // Triangulated points given (AdaptModel's sparse_depth; used by the sparse term and the track
  // check), and frames with any.
  int sparse_depth_points = 0, sparse_depth_frames = 0;
  bool sparse_depth_supervised = false;  // the sparse depth term was on (weight, points, speed if needed)
  // Points marked multi_view_only (the optical flow's) among them, and whether their term
  // (AdaptOptions::flow_points_weight) was on.
  int64_t flow_points = 0;
  int flow_points_frames = 0;
  bool flow_points_supervised = false;
  // Frames with a pre-pass pose for the cost volume's warp (AdaptOptions::geometric_source_pose).
  int geometric_source_frames = 0;
  int pose_supervised_frames = 0;  // frames with a pre-pass pose (AdaptOptions::pose_weight)
  // Checks that would have been kept (options.select_by) but whose track error exceeded the
  // tolerance (options.track_tolerance): what the track check turned down.
  int track_rejected_checks = 0;
  double speed_coverage = 0;     // fraction of frames with a known speed
  bool velocity_supervised = false;
  // Where the speed is known: the metres per unit that velocity_error_m of `before` and `after` is
  // measured with: the scale the velocity term held (also the adapted checkpoint's velocity_ratio,
  // so its depth x velocity_ratio is in metres), or without supervision the kept model's median
  // v dt / |t| on this video. Without speed: the base profile's velocity_ratio.
  double metres_per_unit = 0;
  HeldOutFigures before, after;  // base and kept weights
  // Kept / base: median per held-out triplet of the depth median ratio and the |t| ratio.
  double depth_scale_change = 1, translation_scale_change = 1;
  std::vector<std::string> notes;  // what a user should know (scale drift, early stop, ...)
  std::vector<std::pair<int, double>> loss_curve;      // training loss per logged step
  std::vector<std::pair<int, double>> held_out_curve;  // held-out photometric loss per check (0 = base)
  std::vector<std::pair<int, double>> held_out_average_curve;  // the same for the moving average (ema_decay)
};

// Fine-tunes the model at `base_checkpoint` on frames [first, end) of `source` (any kind) and
// writes `files` unless skipped. Errors: unreadable checkpoint or frame, bad options, non-finite
// loss at the first step. `progress` prints to stderr.
// `sparse_depth` (optional, not owned): per frame of [first, end), triangulated points in the
// source's image pixels (movedepth/core/sparse_depth.h). The held-out frames' points score every
// check (HeldOutFigures::track_*; options.track_tolerance); with options.sparse_depth_weight > 0
// the training frames' points supervise the depth. Fewer lists than decoded frames is an error
// naming it.
// `poses` (optional, not owned): per frame of [first, end), the pre-pass's world_from_cam in metres
// (nullopt where it has none), the target of options.pose_weight.
Result<AdaptReport> AdaptModel(const std::string& base_checkpoint, FrameSource& source, int first, int end,
                               const SpeedAtTime& speed_at, const AdaptOptions& options, const AdaptFiles& files,
                               bool progress = true, const SparseDepthFrames* sparse_depth = nullptr,
                               const std::vector<std::optional<Pose3>>* poses = nullptr);

}  // namespace movedepth
