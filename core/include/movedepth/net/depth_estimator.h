// The MOVEDepth front end as a library: two frames in, depth (mono, multi-view, fused),
// uncertainty and relative pose out. No torch type appears here.
//
// Units: depths are in *network units* (not metres; the mapping stage scales them), the pose
// translation too. Frames: cam_prev_from_cam_cur maps a point in the current camera frame to the
// previous one (x right, y down, z forward).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "movedepth/core/camera.h"
#include "movedepth/core/model_profile.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct DepthEstimate {
  // CV_32F at the input image size, network units.
  cv::Mat depth_mono;
  cv::Mat depth_mvs;
  cv::Mat depth_fused;
  cv::Mat uncertainty;  // U in [0, 1]: the weight of the monocular depth (1 = trust mono)
  Pose3 cam_prev_from_cam_cur = Pose3::Identity();
  double velocity = 0.0;          // what guided the range: official t_z; paper metres per frame
  double range_half_width = 0.0;  // s: bins span D0 (1 -/+ s) (paper) or D0 / (1+s) .. D0 (1+s)
  bool static_fallback = false;   // no previous frame: zero pose, all bins at the prior
};

// Wall time of one stage of the last Estimate, milliseconds: "input" (resize, to tensors), "mono",
// "pose", "mvs_features", "cost_volume", "unet3d", "upsample", "uncertainty_fusion", "output"
// (back to images at the input size).
struct StageTime {
  std::string stage;
  double ms = 0;
};

struct EstimatorOptions {
  int threads = 0;          // CPU threads (0 = all cores)
  bool time_stages = false;  // record last_stage_times() (CPU only; a few clock reads per frame)
  bool fast = true;         // oneDNN path for the 3-D UNet at batch 1
  std::string device = "cpu";  // "cpu" or "cuda" (where LibTorch has CUDA)
};

struct EstimateOptions {
  // Paper rule: the camera's translation since the previous frame in metres where known
  // (speed x dt); otherwise velocity_ratio x |t| of PoseNet.
  std::optional<double> metric_translation_m;
  // Ablation / warm-up: a fixed range half-width s instead of velocity guidance.
  std::optional<double> fixed_half_width;
  // The pose the cost volume warps with instead of PoseNet's: cam_prev_from_cam_cur in network
  // units (a geometric rotation and direction at PoseNet's translation length, as reconstruct's
  // geometry.cost_volume does). DepthEstimate::cam_prev_from_cam_cur stays PoseNet's.
  std::optional<Pose3> cost_volume_prev_from_cur;
  // Ablation (eval --wrong-source): the image the cost volume takes as its source instead of
  // `prev` (same size as `prev`; not owned; PoseNet still sees `prev`). Ignored without `prev`.
  const cv::Mat* cost_volume_source = nullptr;
  // Two-sided cost volume (offline; ablation): a later frame (same size, not owned). Its pose
  // cam_next_from_cam_cur comes from PoseNet (or `cost_volume_next_from_cur`, network units), and
  // the cost volume is the mean of the two sources' group correlations (the range stays the
  // previous frame's). The trained network has only seen one source. Ignored without `prev`.
  const cv::Mat* next = nullptr;
  std::optional<Pose3> cost_volume_next_from_cur;
  // Test-time mirroring (Monodepth2's post-processing): the network runs a second time on the
  // frames mirrored left-right (intrinsics and any given poses mirrored too; without a given
  // cost-volume pose, the mirrored pass warps with the plain pass's PoseNet pose, mirrored, so
  // that both see the same geometry); each depth is the
  // blend, in inverse depth, of the two passes (the mirrored one flipped back): their mean in the
  // middle, the mirrored pass alone in the leftmost 5 % of columns and the plain pass alone in the
  // rightmost 5 %, a linear ramp over the next 5 % on each side. U is blended the same way
  // (linearly). Pose, velocity and range stay the plain pass's. About twice the network time.
  bool flip_average = false;
};

class DepthEstimator {
 public:
  ~DepthEstimator();

  // A model with random initialisation (seeded), for training from scratch.
  static Result<std::unique_ptr<DepthEstimator>> Create(const ModelProfile& profile, uint64_t seed,
                                                        const EstimatorOptions& options = {});
  // Loads a movedepth checkpoint. With `expected_profile` non-empty, a checkpoint of another
  // profile is an error naming both.
  static Result<std::unique_ptr<DepthEstimator>> Load(const std::string& path,
                                                      const EstimatorOptions& options = {},
                                                      const std::string& expected_profile = "");
  // Imports the authors' release: a folder with mono_encoder.pth, mono_depth.pth,
  // pose_encoder.pth, pose.pth, mvs_encoder.pth, reg3d.pth, up.pth and mask_cnn.pth
  // (torch.save state dicts), into the `official` profile.
  static Result<std::unique_ptr<DepthEstimator>> ImportOfficial(const std::string& dir,
                                                                const EstimatorOptions& options = {});

  // Writes an inference checkpoint (weights + profile + format version), atomically.
  // `half` stores weights as float16 (half the size; loaded back as float32); BatchNorm running
  // statistics stay float32. Every method of this class returns LibTorch errors as a Status.
  Status Save(const std::string& path, bool half = false) const;

  // `prev` = nullptr for the first frame of a sequence (static fall-back). Images are 8-bit BGR of
  // any size (both the same); `k` are their intrinsics. In a video (prev = the last call's `cur`)
  // the multi-view features of `prev` are not computed again: the last call's are reused when the
  // network inputs are equal (compared exactly), which gives the same result.
  Result<DepthEstimate> Estimate(const cv::Mat* prev, const cv::Mat& cur, const Intrinsics& k,
                                 const EstimateOptions& options = {});

  // The pose network alone on two frames (any pair, e.g. t-2 and t for pose-graph skip edges):
  // cam_a_from_cam_b with the translation in network units. Same image rules as Estimate.
  Result<Pose3> EstimatePose(const cv::Mat& a, const cv::Mat& b);

  const ModelProfile& profile() const;
  int64_t num_parameters() const;
  // The stages of the last successful Estimate (empty unless EstimatorOptions.time_stages and
  // the device is the CPU).
  const std::vector<StageTime>& last_stage_times() const;
  // How many network passes so far reused the previous call's features for their source (with
  // flip_average an Estimate makes two passes, each of which can count).
  int64_t reused_source_features() const;

  struct Impl;

 private:
  explicit DepthEstimator(std::unique_ptr<Impl> impl);
  Result<DepthEstimate> EstimateUnguarded(const cv::Mat* prev, const cv::Mat& cur, const Intrinsics& k,
                                          const EstimateOptions& options);
  Result<DepthEstimate> EstimateOnce(const cv::Mat* prev, const cv::Mat& cur, const Intrinsics& k,
                                     const EstimateOptions& options);
  Result<Pose3> EstimatePoseUnguarded(const cv::Mat& a, const cv::Mat& b);
  std::unique_ptr<Impl> impl_;
};

}  // namespace movedepth
