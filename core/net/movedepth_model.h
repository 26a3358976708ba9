// Internal: the MOVEDepth model (all sub-modules) and its inference forward pass, with every
// intermediate tensor returned (parity tests compare them stage by stage).
#pragma once

#include <chrono>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include <optional>

#include "movedepth/core/model_profile.h"
#include "movedepth/core/status.h"
#include "networks.h"

namespace movedepth::net {

struct ForwardOutputs {
  std::vector<torch::Tensor> disp;  // sigma_0..sigma_3
  torch::Tensor axisangle, translation;  // B x 3 each (slot 0, already x 0.01)
  torch::Tensor prev_from_cur;           // T_{0->-1}: B x 4 x 4, the pose the cost volume warped with
  torch::Tensor pose_net_prev_from_cur;  // PoseNet's (differs with static_camera or an override)
  torch::Tensor velocity;                // B: what drives the range (t_z or metric v per frame)
  torch::Tensor half_width;              // B: s
  torch::Tensor prior;                   // D0: B x 1 x H' x W'
  torch::Tensor hypotheses;              // B x D x H' x W' (bin 0 = d_max)
  torch::Tensor cost;                    // B x D x G x H' x W' (after the optional weighting)
  torch::Tensor cost_mean_g;             // B x D x H' x W', mean over G before weighting
  torch::Tensor prob;                    // P: B x D x H' x W'
  torch::Tensor depth_mvs_quarter;       // B x H' x W'
  torch::Tensor depth_mvs;               // B x H x W (convex upsampled)
  torch::Tensor entropy;                 // B x 1 x H' x W'
  torch::Tensor uncertainty;             // U: B x 1 x H' x W'
  torch::Tensor uncertainty_full;        // B x 1 x H x W
  torch::Tensor depth_mono;              // B x 1 x H x W
  torch::Tensor depth_fuse;              // B x 1 x H x W
  torch::Tensor feat_cur;                // MVS features of `cur` (B x C x H/4 x W/4)
};

// Optional wall-clock split of one forward into its stages (milliseconds, in order). CPU ops run
// synchronously, so the marks are exact there; on CUDA they would need a synchronize and are not
// meaningful (the estimator only takes them on the CPU).
struct StageClock {
  std::vector<std::pair<std::string, double>> ms;
  std::chrono::steady_clock::time_point last = std::chrono::steady_clock::now();
  void Mark(const char* stage) {
    const auto now = std::chrono::steady_clock::now();
    ms.emplace_back(stage, std::chrono::duration<double, std::milli>(now - last).count());
    last = now;
  }
};

struct ForwardInputs {
  torch::Tensor cur, prev;       // B x 3 x H x W, RGB in [0, 1]
  torch::Tensor K_quarter;       // B x 4 x 4 intrinsics at H/4 x W/4
  torch::Tensor invK_quarter;    // its inverse (the official pipeline passes pinv)
  // Paper rule: metric translation per frame (m) where known (speed x dt); else ratio * |t|.
  std::optional<torch::Tensor> metric_translation_m;  // B
  // Forces a zero pose and range (first frame of a sequence: the static fall-back).
  bool static_camera = false;
  // A fixed range half-width instead of velocity guidance (warm-up, ablation).
  std::optional<double> fixed_half_width;
  // B x 4 x 4 prev_from_cur (network units) the cost volume warps with instead of PoseNet's (the
  // geometric pose of the odometry); PoseNet still runs for the outputs' pose. Ignored with
  // static_camera.
  std::optional<torch::Tensor> prev_from_cur_override;
  // The cost volume's source image instead of `prev` (ablation; PoseNet still sees `prev`).
  torch::Tensor cost_source;
  // Two-sided cost volume (ablation): a later frame; the cost volume is the mean of the two
  // sources' correlations. next_from_cur (B x 4 x 4, network units) from PoseNet unless given.
  torch::Tensor next;
  std::optional<torch::Tensor> next_from_cur_override;
  // Optional: the cost volume's source features (MvsEncode(...).first of `cost_source` or `prev`),
  // computed before: a video's previous frame was the last call's `cur` (ForwardOutputs::feat_cur).
  torch::Tensor feat_prev;
  bool fast_inference = true;  // oneDNN path for the 3-D UNet at batch 1
  StageClock* clock = nullptr;  // optional stage timing (not owned)
};

// The multi-view branch on encoded features (MvsEncode): cost volume around the hypotheses,
// 3-D UNet, localmax depth; with `full`, also the convex-upsampled depth and the uncertainty.
struct MvsOutputs {
  torch::Tensor cost;              // B x D x G x H' x W' (after the optional one-source weighting)
  torch::Tensor cost_mean_g;       // B x D x H' x W'
  torch::Tensor prob;              // B x D x H' x W'
  torch::Tensor depth_quarter;     // B x H' x W'
  torch::Tensor depth;             // B x H x W (full only)
  torch::Tensor entropy;           // B x 1 x H' x W' (full only)
  torch::Tensor uncertainty;       // U: B x 1 x H' x W' (full only)
  torch::Tensor uncertainty_full;  // B x 1 x H x W (full only)
};

class MoveDepthModelImpl : public torch::nn::Module {
 public:
  explicit MoveDepthModelImpl(const ModelProfile& profile);
  // Inference: every stage below in order (parity tests compare the intermediates).
  ForwardOutputs Forward(const ForwardInputs& in);

  // The pieces, shared by Forward and the trainer (one definition of the network's forward).
  // Pose network on the pair (a, b) (channels concatenated in that order): with `invert`,
  // T_{b->a} = a_from_b (the official "invert" for the previous frame), else b_from_a. B x 4 x 4;
  // the raw 6-vector goes to *pose6 if given.
  torch::Tensor PoseForward(const torch::Tensor& a, const torch::Tensor& b, bool invert,
                            torch::Tensor* pose6 = nullptr);
  // Monocular disparities sigma_0..sigma_3 of `img`.
  std::vector<torch::Tensor> MonoForward(const torch::Tensor& img);
  // The profile's velocity from PoseNet's prev_from_cur (official: t_z; paper: velocity_ratio |t|).
  torch::Tensor VelocityFromPose(const torch::Tensor& prev_from_cur) const;
  // The monocular prior D0 of the cost volume: depth of disp[2], detached.
  torch::Tensor Prior(const torch::Tensor& disp2) const;
  // Depth hypotheses around `prior` for velocity v (B) or a fixed half-width s.
  torch::Tensor Hypotheses(const torch::Tensor& prior, const torch::Tensor& velocity,
                           std::optional<double> fixed_half_width, torch::Tensor* half_width = nullptr) const;
  std::pair<torch::Tensor, torch::Tensor> MvsEncode(const torch::Tensor& img);  // features, context
  MvsOutputs MvsForward(const torch::Tensor& feat_cur, const torch::Tensor& context, const torch::Tensor& feat_prev,
                        const torch::Tensor& hypotheses, const torch::Tensor& K_quarter,
                        const torch::Tensor& invK_quarter, const torch::Tensor& prev_from_cur, bool fast_inference,
                        bool full = true, StageClock* clock = nullptr, const torch::Tensor& feat_next = {},
                        const torch::Tensor& next_from_cur = {});
  const ModelProfile& profile() const { return profile_; }
  // Metres per network unit (adaptation to a video whose speed is known sets the model's own).
  void set_velocity_ratio(double metres_per_unit) { profile_.velocity_ratio = metres_per_unit; }
  // The monocular disparity's activation (ModelProfile::disparity_linear_above; checked there).
  void set_disparity_linear_above(double c) { profile_.disparity_linear_above = c; }
  // bfloat16 autocast (CPU) for the convolution stacks only: mono encoder/decoder, pose
  // encoder/decoder, MVS features, the 3-D UNet. Their outputs come back as float32, so the
  // geometry (poses, warps, hypotheses, cost volume, fusion) and the losses stay float32.
  void set_bf16_autocast(bool on) { bf16_autocast_ = on; }
  bool bf16_autocast() const { return bf16_autocast_; }

  ResnetEncoder mono_encoder{nullptr}, pose_encoder{nullptr};
  DepthDecoder mono_depth{nullptr};
  PoseDecoder pose{nullptr};
  Fpn4 mvs_encoder{nullptr};
  Reg3d reg3d{nullptr};
  ConvexUpsample up{nullptr};
  UncertNet mask_cnn{nullptr};

 private:
  ModelProfile profile_;
  bool bf16_autocast_ = false;
};
TORCH_MODULE(MoveDepthModel);

// 4 x 4 K (pixels) of `k`, float32 on the CPU.
torch::Tensor K4x4(const Intrinsics& k);

// Geometry and MVS pieces (batch-size agnostic), exposed for tests and training.
torch::Tensor RotationFromAxisAngle(const torch::Tensor& axisangle);  // B x 3 -> B x 4 x 4
torch::Tensor TransformationFromParameters(const torch::Tensor& axisangle, const torch::Tensor& translation,
                                           bool invert);
torch::Tensor DispToDepth(const torch::Tensor& disp, double min_depth, double max_depth);
// Returns hypotheses B x D x H x W and writes s (B) to *half_width.
torch::Tensor DepthHypotheses(const torch::Tensor& prior, const torch::Tensor& velocity, const ModelProfile& p,
                              torch::Tensor* half_width);
// Hypotheses for a given half-width s (B): the range form of the profile's rule, inverse-uniform bins.
torch::Tensor HypothesesFromHalfWidth(const torch::Tensor& prior, const torch::Tensor& s, const ModelProfile& p);
// Group-correlation cost volume B x D x G x H x W of src features warped into ref.
torch::Tensor CostVolume(const torch::Tensor& ref, const torch::Tensor& src, const torch::Tensor& hypotheses,
                         const torch::Tensor& K, const torch::Tensor& invK, const torch::Tensor& src_from_ref,
                         int groups, bool strided);
torch::Tensor LocalMaxDepth(const torch::Tensor& prob, const torch::Tensor& hypotheses, bool legacy_reversed);
torch::Tensor Entropy(const torch::Tensor& prob);

}  // namespace movedepth::net

namespace movedepth::net {
// Copies an official sub-module state dict (keys without the "<module>/" prefix, e.g.
// "conv0.0.conv.weight" for mvs_encoder) into `model.<module>`. Every key of the sub-module must
// be present with the right shape; extra keys are errors. Messages name `source` and the key.
Status LoadSubmoduleStateDict(MoveDepthModelImpl& model, const std::string& module,
                              const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                              const std::string& source);
}  // namespace movedepth::net
