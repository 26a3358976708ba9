// Self-supervised MOVEDepth training (spec §3-4) behind a torch-free interface.
//
// Data: KITTI-raw-layout drives (real, or made by `movedepth synth`) or any other frame source;
// frames are decoded once, resized to the profile's input size and cached in memory. A sample is
// the triplet (t-1, t, t+1) of one sequence.
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/config.h"
#include "movedepth/core/model_profile.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct TrainConfig {
  std::string profile = "lite";   // builtin name or a profile YAML path
  // Optional: a checkpoint whose weights start a fresh run (fine-tuning). Every parameter and
  // buffer is copied by name; the profiles may differ where no tensor shape changes (num_bins,
  // velocity rule, beta), and a missing or differently shaped tensor is an error naming it.
  // Ignored on --resume (the training checkpoint has the weights).
  std::string init_weights;
  std::vector<std::string> sequences;  // drive / sequence folders (any frame source kind)
  std::string split_file;          // optional Eigen-style split ("folder frame side") over `split_root`
  std::string split_root;
  int camera = 2;
  // Optimisation.
  int batch_size = 4;
  int steps = 6000;
  double learning_rate = 2e-4;
  std::string optimizer = "adam";  // adam (the authors') | sgd (plain; e.g. to compare runs without Adam's
                                   // amplification of rounding noise on near-zero gradients)
  int lr_step = 4500;     // StepLR: multiply by lr_gamma every lr_step steps
  double lr_gamma = 0.1;
  uint64_t seed = 1;
  int threads = 2;
  std::string device = "cpu";
  // Arithmetic of the weights, activations and losses: float32 (training) or float64, a
  // verification mode (several times slower) in which a run's result no longer depends on the
  // order of floating-point sums, so two ways of computing one step (e.g. 2 ranks x batch 1 vs 1
  // process x batch 2) can be compared far below float32 rounding. float64 runs start fresh
  // (no --resume) and write float64 checkpoints.
  std::string precision = "float32";
  // Loading: sequences are decoded into the frame cache by `loader_threads` threads, and with
  // `prefetch` the next batch is assembled (augmented) on a background thread while the current
  // step runs. A batch depends only on (seed, step), so neither changes the result.
  int loader_threads = 2;
  bool prefetch = true;
  // Augmentation.
  double color_jitter_prob = 0.5;  // brightness/contrast/saturation in [0.8, 1.2], hue +-0.1
  bool shared_color_jitter = true;  // one draw per sample (Monodepth2); false = per frame (the authors' code)
  double flip_prob = 0.5;
  // Losses (defaults follow the authors' code, spec §3; each switch is a named deviation).
  double ssim_weight = 0.85;
  double smoothness_weight = 1e-3;
  bool mask_loss = false;        // the undocumented masked-reference consistency loss (x100)
  bool fuse_ssim = false;        // paper: SSIM in L_fuse too (code: L1 only)
  int mono_loss_scales = 4;      // decoder scales in L_mono (spec: 4, Monodepth2); 1 = full resolution only
  int velocity_warmup_steps = 0;  // fixed range (s = depth_bin_fac) before this step (the authors' epochs 0-8)
  // The cost volume's source frame (not in the spec, which builds it from t-1): with
  // max_frame_gap > 1 each sample's source is t-g, g drawn uniformly from 1..max_frame_gap (limited
  // by the sequence's start); PoseNet gives its pose, the velocity guidance its metres (known
  // speeds summed over the g steps), and with velocity_weight > 0 that pose's |t| is supervised
  // too. The photometric losses keep the triplet (t-1, t, t+1). Meant to teach PoseNet that the
  // translation grows with the baseline and to give the cost volume more parallax; 400 adaptation
  // steps from the shipped model did not teach it (README, session 10). 1 = the spec.
  int max_frame_gap = 1;
  // Wider sources in the monocular loss (not in the spec): frames t-2 and t+2 join t-1 and t+1 in
  // L_mono's per-pixel minimum reprojection (and the auto-mask's identity term), warped with the
  // poses composed from consecutive pairs (T_{0->-2} = T_{-1->-2} T_{0->-1}, likewise forward), so
  // PoseNet is asked only for the one-step motion it was trained on. Twice the baseline for the far
  // surfaces and a second chance past an occlusion. Samples whose t-2 or t+2 is outside the sequence
  // use t-1 / t+1 alone. Costs two PoseNet passes and two warps a sample. false = the spec.
  bool wide_sources = false;
  // With wide_sources: frames t-2 and t+2 only at the pixels whose one-step parallax is below this
  // many pixels (at the loss's resolution): the larger of the shifts that t-1's and t+1's warps give
  // the pixel with the current depth (detached). Far surfaces and those near the focus of expansion
  // get the wider baseline; near ones, which t+-2 occludes or loses at the border, keep t-1 / t+1.
  // The auto-mask's identity term leaves them out at the same pixels. 0 = every pixel.
  double wide_sources_below_px = 0.0;
  // Velocity supervision (PackNet-SfM; not in the paper): weight of | velocity_ratio x |t| - v dt |
  // (metres) on frame pairs whose speed is known (KITTI OXTS, a speed log). 0 = off (the spec).
  // With it on, known speeds also set the cost volume's velocity, as inference does.
  double velocity_weight = 0.0;
  // Pose consistency (not in the spec): weight of two terms on PoseNet's raw output (axis-angle in
  // degrees, translation in metres via velocity_ratio, L1): the static pair (frame 0, frame 0)
  // must give no motion, and the reversed pair (0, -1) the negative of (-1, 0). Meant to make the
  // network read the motion from the difference of its two images (without it, 0.73 m for two
  // identical frames at a held-out synthetic stop). Zero motion satisfies both terms: at 0.2 the
  // fine-tune collapsed to it, at 0.02 it did not (README session 11). 0 = off (the spec). Costs
  // two more pose passes a step.
  double pose_consistency_weight = 0.0;
  // Pose supervision from ground-truth poses (not in the spec): where a training sequence has
  // them (synthetic drives, KITTI raw OXTS), each sample adds one PoseNet pair (t-g, t) or (t, t-g),
  // order and g in 0..pose_supervision_max_gap drawn per sample (g = 0: the frame with itself), and
  // the loss adds this weight x the L1 error of PoseNet's raw output against cam_b_from_cam_a
  // (axis-angle in degrees, translation in metres via velocity_ratio; flips mirrored). Meant to
  // make PoseNet read the motion from its two images: trained self-supervised it returns the
  // motion a scene usually has (README, session 11). 0 = off (the spec). Needs ground truth in at
  // least one sequence. Adaptation uses it with its pre-pass trajectory in place of ground truth
  // (AdaptOptions::pose_weight: forward pairs only, g >= 1).
  double pose_supervision_weight = 0.0;
  int pose_supervision_max_gap = 4;
  int pose_supervision_min_gap = 0;       // g drawn from min_gap..max_gap (0: static pairs too)
  bool pose_supervision_reversed = true;  // false: only (t-g, t), the order the photometric losses use
  // The rotation part's weight inside that term (1: a degree counts as a metre). Per-frame rotations
  // are ~0.1-1 deg against ~1 m of translation, and a blind network's best L1 answer is no
  // rotation: weigh it up to make the rotation worth learning.
  double pose_supervision_rotation_weight = 1.0;
  double pose_supervision_translation_weight = 1.0;  // the translation part's weight (0: rotation only)
  // Train only PoseNet, with the pose supervision alone (no depth, MVS or photometric losses): a
  // fast pretraining of the pose network. Needs pose_supervision_weight > 0.
  bool pose_only = false;
  // Dense depth supervision of the multi-view branch (not in the spec): where a training sequence
  // has dense ground-truth depth (synthetic drives, proj_depth/groundtruth), the loss adds this
  // weight x a scale-invariant log-depth L1 of the full-resolution MVS depth: per sample,
  // mean |e - mean(e)| with e = log(D_mvs) - log(D_gt) over the pixels with depth (network units
  // are not metres, and the range is centred on the monocular prior: only the shape is compared).
  // The same term on the fused depth (whose two depths are detached) teaches U to choose. A
  // diagnostic of what the branch can read from its cost volume, and a way to teach it matching
  // on synthetic data. 0 = off (the spec). Needs dense depth in at least one sequence; never used
  // by adaptation.
  double mvs_depth_supervision_weight = 0.0;
  // Sparse depth supervision (not in the spec; adaptation only, not a train key): where a sample's
  // centre frame has triangulated feature tracks (Sequence::sparse_depth), the loss adds this
  // weight x a weighted scale-invariant log-depth L1 (as above, over the tracked pixels) of the
  // monocular depth at full resolution, of the MVS depth, and of the fused depth (which trains U).
  // 0 = off.
  double sparse_depth_weight = 0.0;
  bool sparse_depth_mono = true;  // false: the term on the MVS and fused depths only
  // The same term over the points marked multi_view_only (Sequence::mvs_points: the dense optical
  // flow's two-view depth), on the MVS and fused depths only, with this weight. 0 = off.
  double mvs_points_weight = 0.0;
  // The cost volume warps with the sequence's trajectory (Sequence::world_from_cam: adaptation's
  // pre-pass poses) instead of PoseNet's pose: its rotation and direction, the translation at
  // PoseNet's one-step length x the trajectory's ratio of the source's baseline to the one-step
  // one (TrainingForward). For sources t-g that PoseNet cannot tell apart from t-1. Not a train key.
  bool geometric_source_pose = false;
  // Train only the multi-view branch and the uncertainty (FPN, 3-D UNet, upsampler, UncertNet):
  // DepthNet and PoseNet run frozen (no gradients, batch norm in eval mode) and their terms
  // (L_mono, velocity, pose consistency and supervision) are left out.
  bool mvs_only = false;
  // Train only PoseNet, with the photometric loss through the frozen DepthNet's depth (L_mono at
  // its scales, with the auto-mask) beside the velocity, pose consistency and pose supervision
  // terms: DepthNet, the multi-view branch and U run frozen (no gradients, batch norm in eval
  // mode), the multi-view branch is not run and L_mvs / L_fuse are left out. PoseNet's translation
  // then comes out in the frozen DepthNet's units on each image (what reconstruct's speed scale
  // speed x dt / |t| assumes), while the pose supervision teaches the gaps and the rotation.
  // Excludes pose_only and mvs_only. false = the spec.
  bool pose_photometric_only = false;
  // Data-parallel runs: batch norm statistics over every rank's batch (true) or each rank's own
  // (false, as the authors train with DDP). true also at world size 1 uses the same arithmetic,
  // so a 1-process run with the combined batch reproduces a multi-rank run.
  bool sync_batch_norm = false;
  // Checkpoints and logs.
  std::string out_dir = "runs/train";
  int checkpoint_every = 200;
  int log_every = 10;
};

Result<TrainConfig> LoadTrainConfig(const std::string& path);
std::string TrainConfigToYaml(const TrainConfig& config);

// Data-parallel training on c10d (Gloo on CPU). Every rank runs the same config; `batch_size` is
// per rank (the global batch is batch_size x world_size, the samples of one global batch split by
// rank), gradients are averaged over ranks before each optimiser step, and only rank 0 writes the
// checkpoints, logs and loss curve. --resume needs out_dir on storage every rank can read.
struct DistributedOptions {
  int world_size = 1;
  int rank = 0;
  std::string master = "127.0.0.1:29500";  // rank 0 hosts the TCPStore here
  std::string backend = "auto";            // auto | gloo | nccl (nccl needs a CUDA LibTorch)
  double timeout_s = 300;                  // joining, and every collective: a lost rank fails within this
};
// WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT (as torchrun sets them) over `defaults`; a
// malformed value is an error naming the variable.
Result<DistributedOptions> DistributedOptionsFromEnvironment(DistributedOptions defaults = {});

struct TrainSummary {
  int steps_done = 0;
  double seconds = 0.0;
  double last_loss = 0.0;
  std::string checkpoint;  // the last checkpoint written (rank 0)
  int rank = 0, world_size = 1;
  double weights_fingerprint = 0;  // identical on every rank (checked at each checkpoint and at the end)
  double allreduce_seconds = 0;    // this run's time in the gradient all-reduce (0 for one process)
  double step_seconds = 0;         // this run's time in training steps (forward, backward, all-reduce, update)
  int steps_this_run = 0;
};

// Trains from scratch, or from <out_dir>/last.ckpt when `resume`. Writes last.ckpt every
// checkpoint_every steps (atomically), train_log.csv and loss_curve.png. A non-finite loss stops
// the run with an error and keeps the last good checkpoint. `max_steps_this_run` > 0 stops early
// (for session-limited runs; resume later). Progress goes to stderr.
Result<TrainSummary> RunTraining(const TrainConfig& config, bool resume, int max_steps_this_run = 0,
                                 bool progress = true, const DistributedOptions& distributed = {});

}  // namespace movedepth
