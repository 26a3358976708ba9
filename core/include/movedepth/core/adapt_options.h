// The settings of adapting a model to one video (movedepth/net/adaptation.h), torch-free so the
// reconstruct configuration can bind them (the `adapt:` section of configs/reconstruct.yaml).
#pragma once

#include <cstdint>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

// What chooses the kept weights among the held-out checks (every one must beat the base model's
// held-out photometric loss and pass the track check).
enum class AdaptSelection {
  kPhotometric,  // the lowest held-out photometric loss
  kTracks,       // the lowest held-out track error (AdaptOptions::track_check's points; without
                 // points: as kPhotometric)
};

// The learning rate over the adaptation's steps.
enum class AdaptSchedule {
  kConstant,  // learning_rate throughout
  kCosine,    // learning_rate x (1 + cos(pi s / steps)) / 2 at step s: from learning_rate down to 0
};

struct AdaptOptions {
  int steps = 400;           // optimiser steps (the first of `steps` and `max_minutes` ends the run)
  double max_minutes = 0.0;  // wall-clock budget in minutes; 0 = none
  int batch_size = 4;
  double learning_rate = 3e-4;  // 1e-4 until session 24 (README: with the sparse depth term 3e-4 is better)
  // Over `steps` (a time budget that ends the run early leaves the cosine part way down).
  AdaptSchedule lr_schedule = AdaptSchedule::kConstant;
  int seed = 1;  // data order and augmentation (>= 0): the same seed gives the same weights
  int threads = 2;    // torch intra-op threads (the batch prefetch thread uses the same count)
  // Weight of | velocity_ratio x |t| - v dt | (metres) on pairs whose speed is known; with a speed
  // the adapted depth and pose come out in metres. 0 = off.
  double velocity_weight = 0.05;
  // The velocity term starts after this fraction of the steps, at the metres per unit the model
  // has reached by then (0 = from the start, at the base model's scale).
  double velocity_start = 0.25;
  // bfloat16 autocast for the convolution stacks during the training steps (the geometry, losses
  // and the held-out checks stay float32); for CPUs with AVX512-BF16 or AMX.
  bool bf16 = false;
  // Decoder scales in the monocular loss (training uses 4, as Monodepth2). 1 = full resolution
  // only: measured on KITTI 0013 both faster (0.66 vs 0.87 s a step) and more accurate (metric
  // AbsRel 0.146 vs 0.155) when fine-tuning the trained model on one video.
  int mono_scales = 1;
  // The cost volume's source t-g in training, g drawn from 1..max_frame_gap (TrainConfig::
  // max_frame_gap), its pose velocity-supervised; the photometric losses and the held-out checks
  // keep (t-1, t, t+1). Measured on KITTI 0013 (README): 400 steps leave PoseNet blind to the gap.
  int max_frame_gap = 1;
  // Frames t-2 and t+2 in the monocular loss too, with composed one-step poses (TrainConfig::
  // wide_sources). The held-out checks keep (t-1, t+1).
  bool wide_sources = false;
  // ... only where the one-step parallax is below this many pixels (TrainConfig::
  // wide_sources_below_px); 0 = every pixel.
  double wide_sources_below_px = 0.0;
  // Augmentation of the training triplets (TrainConfig's flips and colour jitter). Off: adapting
  // to one video fits that video's own images, and the held-out triplets are not augmented either.
  // Measured (README, session 16): the held-out loss ends lower on KITTI 0013, the dashcam MP4,
  // the synthetic sample and held-out seed 2002; metric depth on seed 2002 0.210 (0.5 each) -> 0.200.
  double flip_prob = 0.0;
  double color_jitter_prob = 0.0;
  // Exponential moving average of the weights (parameters and float buffers), decay per step
  // min(ema_decay, (1 + t) / (10 + t)) after step t; 0 = off. At each held-out check the average
  // is scored beside the current weights, and whichever has the lower held-out loss can be kept;
  // the training itself is unchanged. Measured on KITTI 0013 (README, session 18): held-out loss
  // 0.28430 -> 0.28101 (0.99: 0.28104: over 400 steps both follow (1 + t) / (10 + t), which
  // stays below 0.99 until t = 890; 0.95 caps it from t = 170), kept at step 400.
  double ema_decay = 0.95;
  // Keep PoseNet's batch-norm statistics as the base model has them (its encoder and decoder run
  // in eval mode during the steps; their weights still train). For a PoseNet trained on other
  // pairs than adaptation's (t-1, t), e.g. pose-supervised on gaps 0..8 in both orders
  // (configs/experiments/train_lite_posenet_s30*.yaml): measured on held-out synthetic seed 2002
  // (README, session 30), 50 steps at learning rate 1e-9, i.e. the statistics alone, took the
  // held-out loss 0.117 -> 0.218, and the 400-step adaptation rolled back; frozen, 0.117 -> 0.118.
  // Off (the statistics follow the video's batches), as before, for the shipped model.
  bool freeze_pose_batch_norm = false;
  // PoseNet's (encoder and decoder) learning rate = learning_rate x this (the schedule applies to
  // both). Measured on held-out synthetic seed 2003 (README, session 31): a PoseNet fine-tuned
  // photometrically at 1e-4 (configs/experiments/train_lite_posenet_s31_photo.yaml) broke within
  // the first 10 steps at 3e-4 (mono loss 0.046 -> 0.173, held-out 0.116 -> 0.44, rolled back),
  // while the whole network at 1e-4 or 3e-5 improved. 1 = one learning rate for every module, as
  // before (the same steps, bit for bit); 0 = PoseNet's weights stay the base's.
  double pose_learning_rate_scale = 1.0;
  // Weight of the edge-aware disparity smoothness in the monocular loss (TrainConfig::
  // smoothness_weight; training and Monodepth2: 1e-3). Where the image has no texture the
  // photometric loss is flat and this term, with the sparse depth term at the corners, decides
  // the depth there.
  double smoothness_weight = 1e-3;
  // Weight of the sparse depth term (TrainConfig::sparse_depth_weight): feature tracks triangulated
  // with the trajectory of a pre-pass with the base model (reconstruct --adapt and movedepth adapt
  // run one; AdaptModel takes the points) supervise the shape of the mono, MVS and fused depth.
  // 0 = off (the pre-pass then runs for track_check only). 0.1 by default since session 23: with
  // the disparity's linear tail it lowers the metric AbsRel of every synthetic drive (seeds 2002 /
  // 2003 0.1753 -> 0.1331, 0.1873 -> 0.1380; the sample 0.1193 -> 0.1145), where 0.5 makes the
  // sample worse (0.1260). KITTI 0013, scored only: 0.1348 / 0.1465 -> 0.1265 / 0.1349 (metric /
  // median-scaled). Also without speed unless sparse_depth_needs_speed.
  double sparse_depth_weight = 0.1;
  // Corners per frame of the pre-pass's feature tracks (its sparse depth, track check and poses);
  // 0 = geometry.max_features. Its own budget, so that the front end's (the trajectory and the
  // depth calibration's points) can change without changing the adaptation: 1,000 in the pre-pass
  // made synthetic seed 2003 worse (README session 24).
  int pre_pass_max_features = 500;
  bool sparse_depth_mono = true;  // false: only the MVS and fused depths get the term
  // Weight of a second sparse term, on the MVS and fused depths only: the pre-pass's dense
  // optical flow triangulated with its trajectory (mapping/flow_depth.h, the depth_calibration.flow_*
  // settings), each point within depth_calibration.flow_max_log_ratio_to_depth in |log| of the base
  // model's depth (the video's median ratio divided out). The monocular depth and the track check
  // never see these points: they teach the multi-view branch what its cost volume should find
  // (issue 14). Needs sparse_depth_weight's conditions (speed where sparse_depth_needs_speed) and
  // geometry.enabled. This weight alone switches them (depth_calibration.flow: false does not).
  // 0 = off.
  double flow_points_weight = 0.0;
  // The cost volume in training warps with the pre-pass's trajectory (its rotation and direction,
  // PoseNet's one-step length x the trajectory's ratio of baselines; TrainConfig::
  // geometric_source_pose) instead of PoseNet's pose: with max_frame_gap > 1 PoseNet gives sources
  // t-2, t-3 the one-step translation (measured on KITTI 0013, README), so their cost volume
  // cannot match. Inference then wants the same poses (`eval --poses`, reconstruct's
  // geometry.cost_volume). The held-out checks keep PoseNet's pose (they judge the kept weights
  // with a cost volume this option does not train: a known limit of this experiment).
  bool geometric_source_pose = false;
  // The sparse depth term only where the input's speed is known (OXTS, a speed log). Without speed
  // the reconstruction's scale comes from the camera height of the adapted depth, and the term
  // moves it: on KITTI as a dashcam video the path went 175.1 -> 166.3 m of 173.0 and the metric
  // AbsRel 0.1398 -> 0.1471. Off by default, because the synthetic drives without speed gain
  // from the term (seed 2002: 0.1991 -> 0.1514, path 94.3 -> 93.9 m of 90.0; README, session 23).
  bool sparse_depth_needs_speed = false;
  // The track check: the same pre-pass's points in the held-out frames score the fused depth at
  // every check (scale-invariant log error; HeldOutFigures::track_error_fused). The kept weights
  // are chosen among the checks whose track error is at most (1 + track_tolerance) x the base
  // model's; none: the base is kept (rolled back). false = no pre-pass for it (the sparse term
  // still runs one). A guard against damage, not a yardstick: measured (README, session 20) on
  // KITTI 0013 and its dashcam video the track error halves (0.35 -> 0.15, 0.37 -> 0.19) as the
  // depth improves, but on synthetic seed 2002 it rises by up to 8.7 % while AbsRel falls from
  // 0.30 to 0.21 (moving traffic carries tracks); 0.25 leaves such runs alone.
  bool track_check = true;
  double track_tolerance = 0.25;
  // Measured (README, session 20): tracks instead of photometric keeps other weights on 3 of 4
  // drives: dashcam metric AbsRel 0.1535 -> 0.1458 but t_err 1.85 -> 3.19 %; KITTI 0.1411 ->
  // 0.1420; synthetic seeds 2002 / 2003 (1242 x 375) 0.203 -> 0.230 and 0.180 -> 0.216.
  // Session 25 (README): the current weights at a check are one noisy iterate, and with the sparse
  // depth term on, the held-out track error ordered one run's checks as the dense truth did (not
  // fully held out: the same 3-D points train in the neighbouring frames). Tracks among the
  // averages is the default since: on synthetic seed 2003 with adapt.seed 2 the old rule kept
  // the current weights at step 300 (metric AbsRel 0.1297), the new one the average at step 400
  // (0.1142; seed 1: 0.1126 either way); on seed 2002 and the sample (seed 1) 0.1153 -> 0.1170 and
  // 0.1130 -> 0.1149; KITTI 0013, its dashcam video and the no-speed image folder keep the same check.
  AdaptSelection select_by = AdaptSelection::kTracks;
  // With ema_decay > 0: only the moving average's checks are candidates for the kept weights (the
  // current weights are still scored and logged). One iterate is noisier than the average.
  bool select_average_only = true;
  int holdout_every = 8;     // triplet i is held out when i % holdout_every == holdout_every / 2
  int validate_every = 50;   // steps between held-out checks (and one at the end)
  // A video is static (nothing to learn from) when the median mean-absolute grey change between
  // consecutive frames is below this (0..1), or the median known speed is below min_speed_mps.
  double min_image_change = 0.004;
  double min_speed_mps = 0.5;
  // With speeds for some frames but fewer than this fraction, the log does not cover the video.
  double min_speed_coverage = 0.9;

  // Pose supervision by the pre-pass's trajectory (the feature tracks' bundle-adjusted poses, in
  // metres): TrainConfig::pose_supervision_* with these weights, pairs (t-g, t), g in
  // 1..pose_max_gap (forward in time, as the photometric losses and the cost volume ask PoseNet;
  // PoseNet gives a pair and its reverse the same motion, so reversed pairs fight it). Rotation
  // (degrees, x pose_rotation_weight) from the first step; translation (metres) only where the
  // velocity term runs, from its start at the metres per unit it sets (without speed the
  // network's units and the trajectory's metres have no agreed scale). 0 = off. Measured (README,
  // session 21) on KITTI 0013 at 0.02: PoseNet's rotation 0.072 -> 0.101 deg a pair (truth 0.174),
  // metric AbsRel 0.1411 either way, median-scaled 0.1494 -> 0.1518, d1 0.818 -> 0.830.
  double pose_weight = 0.0;
  double pose_rotation_weight = 10.0;
  double pose_translation_weight = 1.0;  // the translation part (metres); 0 = rotation only
  int pose_max_gap = 4;

  // The monocular disparity's activation during and after adaptation (ModelProfile::
  // disparity_linear_above): 0 = the model's own; c in (0.5, 1) = the sigmoid up to c, then a
  // straight line, so the depth can go below the profile's min_depth. A model's depth has a floor
  // at min_depth x its metres per unit: 5.4-5.9 m on KITTI 0013 after adaptation, where 2.6 % of the
  // LiDAR pixels are nearer (AbsRel 0.49 there). The base model's held-out loss stays the
  // yardstick; rolled back, the base's activation is kept too. Measured (README, session 22): at
  // 0.9 the held-out loss is lower on all five drives tried (KITTI 0.28101 -> 0.27906, its dashcam
  // video, synthetic seeds 2002 / 2003, the sample); the synthetic seeds' dense truth prefers 0.8 to
  // 0.9 on both and on the sample (median-scaled 0.2059 -> 0.1807, 0.1821 -> 0.1665 at 0.8), so 0.8; KITTI
  // (scored only) metric AbsRel 0.1411 -> 0.1348 (0.9: 0.1331).
  double disparity_linear_above = 0.8;

  // The learning rate of the update after `step` steps (0-based) under lr_schedule.
  double LearningRateAt(int64_t step) const;

  // Whether the adaptation wants the pre-pass (its triangulated tracks or its poses).
  bool UsesPrePass() const {
    return sparse_depth_weight > 0 || track_check || pose_weight > 0 || flow_points_weight > 0 || geometric_source_pose;
  }

  // Ranges; `where` prefixes the key in messages (e.g. "adapt").
  Status Validate(const std::string& where) const;
};

}  // namespace movedepth
