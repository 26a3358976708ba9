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
  torch::Tensor t_source;           // T_{0->source}: the cost volume's pose (t_m1 without a source)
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
TrainingForwardOutputs TrainingForward(MoveDepthModelImpl& model, const torch::Tensor frames[3],
                                       const torch::Tensor& Kq, const torch::Tensor& invKq, bool velocity_warmup,
                                       const torch::Tensor& metric_velocity = {}, const torch::Tensor& source = {},
                                       bool frozen_mono_pose = false);

}  // namespace movedepth::net
