// Internal: the trainer's data path and losses, shared by `train` (trainer.cc) and the
// adaptation to one input (adaptation.cc). Frames are cached once at the network size; a batch is
// a pure function of (seed, step); the losses are spec §3's plus the optional velocity term.
#pragma once

#include <torch/torch.h>

#include <array>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "movedepth/core/adapt_options.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/sparse_depth.h"
#include "movedepth/net/training.h"
#include "movedepth_model.h"
#include "training_forward.h"

namespace movedepth::net::training {

struct Sequence {
  std::string path;
  std::vector<cv::Mat> rgb;  // CV_8UC3 RGB at the network size
  Intrinsics k;              // at the network size
  // Per cached frame: timestamp (s) and forward speed (m/s) where known.
  std::vector<double> timestamp_s;
  std::vector<std::optional<double>> speed_mps;
  // Metres travelled from cached frame i-1 to i (index i; NaN where a speed is missing; [0] = NaN):
  // mean speed of the two frames x time between them.
  std::vector<double> step_m;
  // Ground-truth world_from_cam per cached frame (metres), where the source has one and
  // DecodeSequence was asked for them (adaptation: its pre-pass trajectory, AdaptOptions::
  // pose_weight); else empty.
  std::vector<std::optional<Pose3>> world_from_cam;
  // Dense ground-truth depth per cached frame (CV_32F at the network size, metres, 0 = none; nearest
  // neighbour from the source resolution), where the drive has it and the trainer asked; else empty.
  std::vector<cv::Mat> depth_gt;
  // Sparse depth per cached frame, from triangulated feature tracks (SetSparseDepth), or empty:
  // one row per point (CV_32F, N x 4): x, y in normalised image coordinates (-1..1, pixel centres
  // as grid_sample with align_corners = false), metres, weight > 0.
  std::vector<cv::Mat> sparse_depth;
  // The same rows for the points marked multi_view_only (the optical flow's), apart: they
  // supervise only the MVS and fused depths (TrainConfig::mvs_points_weight); empty where none.
  std::vector<cv::Mat> mvs_points;
};

struct SampleRef {
  int seq, index;  // centre frame; index-1 and index+1 exist
};

// The speed (m/s) at a timestamp, nullopt where unknown; empty = the frames' own speed.
using SpeedAt = std::function<std::optional<double>(double timestamp_s)>;

// Decodes frames [first, end) of `source` at the profile's size. A frame that fails to decode is
// an error naming it. Fewer than 3 frames is an error.
Result<Sequence> DecodeSequence(FrameSource& source, int first, int end, const ModelProfile& p,
                                const SpeedAt& speed_at = {}, bool ground_truth_poses = false);

// Fills s.depth_gt from the dense ground truth of a synthetic drive (synth_layout), cached frame i
// = source frame i; leaves it empty where the source has none. An unreadable depth PNG is an error
// naming it.
Status AddDenseDepth(Sequence& s, const FrameSource& src);

// Fills s.sparse_depth (and s.mvs_points with the points marked multi_view_only) from per-frame
// points in the pixels of a width x height input image (frames[i] = cached frame i; points outside
// the image, or without a finite positive depth and weight, are left out).
// Fewer lists than cached frames is an error.
Status SetSparseDepth(Sequence& s, const SparseDepthFrames& frames, int width, int height);

// PoseNet's raw 6-vector for the pair (a, b) as ground truth: cam_b_from_cam_a as axis-angle
// (radians) and translation (metres). With `flip` both images are mirrored left-right, and so is
// the motion: (wx, -wy, -wz, -tx, ty, tz).
std::array<double, 6> PoseTarget(const Pose3& world_from_a, const Pose3& world_from_b, bool flip);

struct Batch {
  torch::Tensor raw[3], aug[3];  // frames -1, 0, +1: B x 3 x H x W
  // With TrainConfig::wide_sources: frames -2 and +2 (B x 3 x H x W each; the -1 / +1 frame where
  // the sequence has none) and which samples have them (B x 2, 1 = the frame exists); else undefined.
  torch::Tensor raw_wide[2], aug_wide[2], wide_valid;
  torch::Tensor K, invK, Kq, invKq;
  torch::Tensor step_m;  // B x 2: metres travelled between frames (-1, 0) and (0, +1); NaN = unknown
  // With TrainConfig::max_frame_gap > 1: the cost volume's source frame t-g per sample (g drawn
  // from 1..max_frame_gap) and the metres from it to frame 0 (NaN = unknown); else undefined.
  torch::Tensor source_aug, source_m;
  // With TrainConfig::pose_supervision_weight > 0: one PoseNet pair per sample (frames a, b,
  // augmented like the triplet) and its target (B x 6, PoseTarget; NaN where a pose is unknown);
  // else undefined.
  torch::Tensor pose_a, pose_b, pose_target;
  // With TrainConfig::mvs_depth_supervision_weight > 0: frame 0's dense depth, B x 1 x H x W
  // (metres, 0 = none; flipped with the sample); else undefined.
  torch::Tensor depth_gt;
  // With TrainConfig::sparse_depth_weight > 0 (PlainBatch: whenever the sequence has points):
  // frame 0's sparse depth, B x N x 4 (Sequence::sparse_depth's rows, x negated for a flipped
  // sample; N = the batch's most, padded with weight 0); else undefined.
  torch::Tensor sparse_depth;
  // With TrainConfig::mvs_points_weight > 0: frame 0's Sequence::mvs_points, the same layout.
  torch::Tensor mvs_points;
  // With TrainConfig::geometric_source_pose: T_{0->source} (B x 4 x 4) and the length of the step
  // (-1, 0) (B), metres, from Sequence::world_from_cam (mirrored with the sample); NaN where a pose
  // is missing (TrainingForward then keeps PoseNet's).
  torch::Tensor geo_source_from_cur_m, geo_step_m;
  // This batch is samples [first_sample, first_sample + B) of a global batch of global_batch
  // (data-parallel ranks each hold a slice); per-sample noise is drawn for the global batch.
  int64_t first_sample = 0, global_batch = 0;
};

// The batch of `step`: samples drawn from an epoch permutation of `samples` seeded by c.seed,
// flipped and colour-jittered as c says. With world > 1 the global batch is c.batch_size x world
// and this is rank's slice of it: the ranks together see exactly what one process with the
// combined batch would.
Batch MakeBatch(const std::vector<Sequence>& seqs, const std::vector<SampleRef>& samples, const TrainConfig& c,
                int64_t step, torch::Device dev, IntrinsicsRule rule, int rank = 0, int world = 1);
// Exactly these samples, no augmentation (held-out checks).
Batch PlainBatch(const std::vector<Sequence>& seqs, const std::vector<SampleRef>& samples, torch::Device dev,
                 IntrinsicsRule rule);

struct Losses {
  torch::Tensor total, mono, mvs, fuse, mask;
  torch::Tensor velocity;  // mean |metric |t| - speed x dt| (m) over pairs with a known speed; 0 if none
  torch::Tensor pose_consistency;  // static-pair + reversed-pair term (TrainConfig); 0 if off
  // Pose supervision (TrainConfig): the term (rotation_weight x rotation + translation), and its parts over the known pairs:
  // mean rotation error (degrees, L1 of the axis-angle) and translation error (metres, L1); 0 if off.
  torch::Tensor pose_supervision, pose_rotation_error_deg, pose_translation_error_m;
  // Dense depth supervision (TrainConfig) of the MVS depth and of the fused depth (the latter
  // trains U: both depths are detached in it); 0 if off.
  torch::Tensor mvs_depth_supervision, fuse_depth_supervision;
  // Sparse depth supervision (TrainConfig) of the mono, MVS and fused depths; 0 if off.
  torch::Tensor sparse_mono, sparse_mvs, sparse_fuse;
  // The same fit to the multi-view-only points (TrainConfig::mvs_points_weight) of the MVS and
  // fused depths; 0 if off.
  torch::Tensor points_mvs, points_fuse;
  // The monocular depth at full resolution (scale 0 upsampled; undefined with mvs_only).
  torch::Tensor depth_mono;
  net::TrainingForwardOutputs forward;
};

// How a depth map agrees with sparse points (Batch::sparse_depth, B x N x 4), per sample: with
// e = log D - log z at each point (D sampled bilinearly from depth, B x 1 x H x W, where the point
// is), `shape` is the weighted mean |e - mean e| (the scale-invariant log-depth L1: 0.01 is about
// 1 % relative error after the best scale), `log_scale` the weighted mean e (log of the depth's
// scale against the points), `points` the weight summed (0: the sample has no point; its
// figures are then 0).
struct SparseDepthFit {
  torch::Tensor shape, log_scale, points;  // B each
};
SparseDepthFit FitSparseDepth(const torch::Tensor& depth, const torch::Tensor& sparse_depth);

// The sum of a per-rank count over every rank (data-parallel training); empty = one process.
using SumOverRanks = std::function<double(double)>;

// Spec §3's losses; with c.velocity_weight > 0 also the velocity supervision term (PackNet-SfM):
// | velocity_ratio x |t| - step_m | on every pair whose speed is known. Known speeds also set the
// cost volume's velocity (as inference does with a known speed). Means over masked pixels (the
// auto-mask, the known-speed pairs) divide by the count over the global batch (`sum_over_ranks`),
// scaled so that the ranks' average gradient is that of one process with the combined batch.
Losses TrainingLosses(MoveDepthModelImpl& m, const Batch& b, const TrainConfig& c, int64_t step,
                      const SumOverRanks& sum_over_ranks = {});

Status WriteLossCurve(const std::string& path, const std::vector<std::pair<int, double>>& pts,
                      const std::string& label = "total loss");

// Copies every parameter and buffer of the checkpoint at `path` into `model` by name.
Status InitWeightsFrom(const std::string& path, MoveDepthModelImpl& model);

// T_{0->far} from one-step transforms (B x 4 x 4): far_from_near x near_from_0 (wide sources:
// T_{0->-2} = T_{-1->-2} T_{0->-1}).
torch::Tensor ComposeSteps(const torch::Tensor& far_from_near, const torch::Tensor& near_from_0);

uint64_t Mix(uint64_t a, uint64_t b);

// Adaptation's optimiser: Adam over two parameter groups, the rest of the network (group 0) and
// PoseNet's encoder and decoder (group 1, learning rate x AdaptOptions::pose_learning_rate_scale).
std::unique_ptr<torch::optim::Adam> AdaptationOptimizer(MoveDepthModelImpl& model, const AdaptOptions& o);
// Sets both groups' learning rates for `step` (AdaptOptions::LearningRateAt, group 1 scaled).
void SetAdaptationLearningRate(torch::optim::Adam& opt, const AdaptOptions& o, int64_t step);

}  // namespace movedepth::net::training
