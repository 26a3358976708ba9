#include "movedepth/core/adapt_options.h"

#include <algorithm>
#include <cmath>

#include "movedepth/core/model_profile.h"

namespace movedepth {

double AdaptOptions::LearningRateAt(int64_t step) const {
  if (lr_schedule == AdaptSchedule::kConstant) return learning_rate;
  const double f = std::clamp(static_cast<double>(step) / std::max(1, steps), 0.0, 1.0);
  return learning_rate * 0.5 * (1.0 + std::cos(M_PI * f));
}

Status AdaptOptions::Validate(const std::string& where) const {
  auto bad = [&](const std::string& key, const std::string& why) {
    return InvalidArgument(where + "." + key + ": " + why);
  };
  if (steps < 1 || steps > 10000000) return bad("steps", "must be in 1..10000000");
  if (!(max_minutes >= 0) || max_minutes > 1e6) return bad("max_minutes", "must be >= 0 (0 = no limit)");
  if (batch_size < 1 || batch_size > 256) return bad("batch_size", "must be in 1..256");
  if (!(learning_rate > 0) || learning_rate > 1) return bad("learning_rate", "must be in (0, 1]");
  if (!(pose_learning_rate_scale >= 0) || pose_learning_rate_scale > 100) {
    return bad("pose_learning_rate_scale", "must be in [0, 100]");
  }
  if (seed < 0) return bad("seed", "must be >= 0");
  if (threads < 1 || threads > 1024) return bad("threads", "must be in 1..1024");
  if (!(velocity_weight >= 0) || velocity_weight > 100) return bad("velocity_weight", "must be in [0, 100]");
  if (!(velocity_start >= 0) || velocity_start > 1) return bad("velocity_start", "must be in [0, 1]");
  if (mono_scales < 1 || mono_scales > 4) return bad("mono_scales", "must be in 1..4");
  if (max_frame_gap < 1 || max_frame_gap > 100) return bad("max_frame_gap", "must be in 1..100");
  if (!(wide_sources_below_px >= 0) || wide_sources_below_px > 1000) {
    return bad("wide_sources_below_px", "must be in [0, 1000] (0 = every pixel)");
  }
  if (wide_sources_below_px > 0 && !wide_sources) return bad("wide_sources_below_px", "needs wide_sources: true");
  if (!(flip_prob >= 0) || flip_prob > 1) return bad("flip_prob", "must be in [0, 1]");
  if (!(color_jitter_prob >= 0) || color_jitter_prob > 1) return bad("color_jitter_prob", "must be in [0, 1]");
  if (!(ema_decay >= 0) || ema_decay >= 1) return bad("ema_decay", "must be in [0, 1) (0 = off)");
  if (!(smoothness_weight >= 0) || smoothness_weight > 10) return bad("smoothness_weight", "must be in [0, 10]");
  if (!(sparse_depth_weight >= 0) || sparse_depth_weight > 100) {
    return bad("sparse_depth_weight", "must be in [0, 100]");
  }
  if (!(flow_points_weight >= 0) || flow_points_weight > 100) {
    return bad("flow_points_weight", "must be in [0, 100]");
  }
  if (pre_pass_max_features != 0 && (pre_pass_max_features < 8 || pre_pass_max_features > 100000)) {
    return bad("pre_pass_max_features", "must be 0 (geometry.max_features) or in 8..100000");
  }
  if (!(track_tolerance >= 0) || track_tolerance > 10) return bad("track_tolerance", "must be in [0, 10]");
  if (!(pose_weight >= 0) || pose_weight > 100) return bad("pose_weight", "must be in [0, 100]");
  if (!(pose_rotation_weight >= 0) || pose_rotation_weight > 1000) return bad("pose_rotation_weight", "must be in [0, 1000]");
  if (!(pose_translation_weight >= 0) || pose_translation_weight > 1000) {
    return bad("pose_translation_weight", "must be in [0, 1000]");
  }
  if (pose_max_gap < 1 || pose_max_gap > 100) return bad("pose_max_gap", "must be in 1..100");
  if (!IsValidDisparityLinearAbove(disparity_linear_above)) {
    return bad("disparity_linear_above", "must be 0 (the model's own) or in (0.5, 1)");
  }
  if (holdout_every < 2 || holdout_every > 1000) return bad("holdout_every", "must be in 2..1000");
  if (validate_every < 1) return bad("validate_every", "must be >= 1");
  if (!(min_image_change >= 0) || min_image_change > 1) return bad("min_image_change", "must be in [0, 1]");
  if (!(min_speed_mps >= 0)) return bad("min_speed_mps", "must be >= 0");
  if (!(min_speed_coverage >= 0) || min_speed_coverage > 1) return bad("min_speed_coverage", "must be in [0, 1]");
  return Status::Ok();
}

}  // namespace movedepth
