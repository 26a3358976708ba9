// MOVEDepth model profiles: the architecture and the rules that differ between the paper, the
// authors' release and our CPU profile (spec: ../shared/design/movedepth_spec.md §1-2, §7).
//
//   official  bit-compatible with the authors' release: strided grouping, the ratio velocity rule
//             s = 0.3 * 30 * t_z without clamp, legacy reversed-bin decoding, one-source weighting.
//   paper     full size, consistent bin decoding, contiguous groups, the paper's velocity rule made
//             dimensionally sane: s = clamp(beta * v, 0, s_max), v = metric translation per frame.
//   lite      the CPU profile: smaller encoder widths and input size, the paper's rules.
#pragma once

#include <string>

#include "movedepth/core/camera.h"

#include "movedepth/core/status.h"

namespace movedepth {

enum class VelocityRule {
  kOfficial,  // s = depth_bin_fac * velocity_ratio * t_z; d_min = D0 / (1 + s), d_max = D0 * (1 + s)
  kPaper,     // s = clamp(beta * v, 0, s_max), v in m/frame; d_min = D0 (1 - s), d_max = D0 (1 + s)
};

struct ModelProfile {
  std::string name = "paper";
  // Network input size (pixels); multiples of 32.
  int width = 640;
  int height = 192;
  // Encoders (DepthNet and PoseNet): ResNet depth and a channel multiplier (1 = the paper's).
  int resnet_layers = 18;
  double encoder_width = 1.0;
  double decoder_width = 1.0;
  // MVS: bins D, groups G, FPN and UNet base widths.
  int num_bins = 16;
  int num_groups = 16;
  int fpn_base = 8;
  int reg3d_base = 16;
  bool strided_grouping = false;     // official: group g = mean of channels g, g + G
  bool legacy_reversed_bins = false;  // official: index 0 decodes to d_min
  bool one_source_weighting = false;  // official eval's (identity-up-to-1e-8) weighting
  // official: quarter-resolution K = normalised K x (W/4, H/4) (no half-pixel shift), the
  // convention the released weights were trained with; else exact pixel-centre rescaling.
  bool legacy_intrinsics = false;
  // Depth range of the sigmoid-to-depth mapping (network units).
  double min_depth = 0.1;
  double max_depth = 100.0;
  // The monocular decoder's disparity activation: 0 = the sigmoid (the spec). c in (0.5, 1): the
  // sigmoid up to the value c, then its tangent there, a straight line (value and slope continuous),
  // so disparity can exceed 1 and depth fall below min_depth. Identical to the sigmoid wherever it
  // is below c. Adaptation sets it (AdaptOptions::disparity_linear_above): a trained model's depth
  // bottoms out at min_depth units, measured on KITTI 0013 at 5.4-5.9 m after adaptation
  // (README, session 22).
  double disparity_linear_above = 0.0;
  // Velocity guidance.
  VelocityRule velocity_rule = VelocityRule::kPaper;
  double depth_bin_fac = 0.3;   // official rule
  double beta = 0.15;           // paper rule, per metre per frame
  double s_max = 0.99;          // paper rule clamp
  // Metres per network unit: the official rule's z_scale (s = depth_bin_fac * ratio * t_z), the
  // paper rule's metric velocity (ratio * |t|) when no speed is known, and the odometry's scale
  // before its first estimate. One constant; `z_scale` in older YAML is read as this key.
  double velocity_ratio = 30.0;

  // Checks ranges and divisibility; `where` names the source (file) in messages.
  Status Validate(const std::string& where) const;
};

// Whether `c` is a valid ModelProfile::disparity_linear_above: 0 (the sigmoid) or in (0.5, 1).
inline bool IsValidDisparityLinearAbove(double c) { return c == 0 || (c > 0.5 && c < 1); }

// The rule that maps the input camera's intrinsics to the network's resolutions.
IntrinsicsRule ProfileIntrinsicsRule(const ModelProfile& profile);
// Intrinsics at the network input size (profile.width x profile.height) of a camera `k`.
Intrinsics NetworkIntrinsics(const Intrinsics& k, const ModelProfile& profile);
// Intrinsics of the cost volume (a quarter of the network size) of a camera `k`.
Intrinsics CostVolumeIntrinsics(const Intrinsics& k, const ModelProfile& profile);

// Built-in profiles by name: "official", "paper", "lite".
Result<ModelProfile> BuiltinModelProfile(const std::string& name);
// A profile YAML: `base: official|paper|lite` then any field above as an override.
Result<ModelProfile> LoadModelProfile(const std::string& path);
// The same from YAML text (a checkpoint's embedded profile); `where` names it in errors.
Result<ModelProfile> ParseModelProfile(const std::string& yaml_text, const std::string& where);
std::string ModelProfileToYaml(const ModelProfile& profile);

}  // namespace movedepth
