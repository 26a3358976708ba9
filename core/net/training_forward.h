// Internal: the network forward of a training step, built from the model's own pieces
// (PoseForward, MonoForward, Hypotheses, MvsEncode, MvsForward), so training and inference run
// one definition of the network. The losses are computed from these outputs in trainer.cc.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "movedepth_model.h"

namespace movedepth::net {

struct TrainingForwardOutputs {
  torch::Tensor t_m1, t_p1;         // T_{0->-1} (prev_from_cur) and T_{0->+1}: B x 4 x 4
  torch::Tensor pose6_m1;           // PoseNet's raw output for (-1, 0): B x 6 (axis-angle, translation)
  torch::Tensor t_source;           // T_{0->source}: PoseNet's (t_m1 without a source)
  torch::Tensor t_cost_volume;      // the cost volume's T_{0->source} (t_source, or the trajectory's), detached
  std::vector<torch::Tensor> disp;  // sigma_0..sigma_3 of frame 0
  torch::Tensor hypotheses;         // B x D x H/4 x W/4 (detached prior and pose)
  torch::Tensor feat_cur, context, feat_prev;
  MvsOutputs mvs;                   // the multi-view branch (pose detached), full outputs
  torch::Tensor depth_mono;         // B x 1 x H x W, detached
  torch::Tensor depth_fuse;         // U mono + (1 - U) MVS, both depths detached (trains U only)
};

// frames: -1, 0, +1 (B x 3 x H x W, RGB in [0, 1]); Kq/invKq at a quarter of the network size.
// `velocity_warmup`: the profile's fixed half-width instead of velocity guidance.
// `source` (B x 3 x H x W, optional): the cost volume's source frame (e.g. t-g); undefined = frame
// -1. `metric_velocity` (B, metres from the source to frame 0; NaN = unknown; undefined = none
// known): the paper rule's velocity where known, as inference uses a known speed; else ratio x |t|.
// `frozen_mono_pose`: DepthNet and PoseNet run without gradients (TrainConfig::mvs_only).
// `geo_source_from_cur_m` (B x 4 x 4) and `geo_step_m` (B), optional (TrainConfig::
// geometric_source_pose): a trajectory's T_{0->source} and its length of the step (-1, 0), in
// metres; where both are finite (and the step > 1 cm) the cost volume warps with that rotation and
// direction, its translation at PoseNet's one-step length x the trajectory's ratio of the two
// baselines (network units without a metric scale); elsewhere with PoseNet's pose. t_source stays
// PoseNet's (its velocity term).
// `pose_alone` (TrainConfig::pose_photometric_only): DepthNet runs without gradients and the
// multi-view branch is not run (hypotheses, features, mvs, depth_mono, depth_fuse and t_cost_volume
// undefined).
TrainingForwardOutputs TrainingForward(MoveDepthModelImpl& model, const torch::Tensor frames[3],
                                       const torch::Tensor& Kq, const torch::Tensor& invKq, bool velocity_warmup,
                                       const torch::Tensor& metric_velocity = {}, const torch::Tensor& source = {},
                                       bool frozen_mono_pose = false, const torch::Tensor& geo_source_from_cur_m = {},
                                       const torch::Tensor& geo_step_m = {}, bool pose_alone = false);

}  // namespace movedepth::net
