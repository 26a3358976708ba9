// The parity fixture's closed-form weights (../shared/fixtures/movedepth_parity/README.md §3),
// written from that description.
#pragma once

#include <torch/torch.h>

#include <cmath>
#include <string>

#include "movedepth_model.h"

namespace movedepth::testing {

inline double SubmoduleGain(const std::string& s) {
  if (s == "pose" || s == "reg3d") return 1.6;
  if (s == "mvs_encoder") return 1.4;
  if (s == "up") return 2.0;
  return 0.9;  // mono_encoder, mono_depth, pose_encoder, mask_cnn
}

inline int KeyHash(const std::string& k) {
  long long h = 0;
  for (size_t j = 0; j < k.size(); ++j) h += static_cast<long long>(j + 1) * static_cast<unsigned char>(k[j]);
  return static_cast<int>(h % 9973);
}

// Fills `t` (named `module/key`) by the rule. Returns false for tensors left alone.
inline bool FillClosedForm(const std::string& module, const std::string& key, torch::Tensor t) {
  const std::string name = module + "/" + key;
  const int h = KeyHash(name);
  const int64_t n = t.numel();
  const auto ends_with = [&](const std::string& suffix) {
    return key.size() >= suffix.size() && key.compare(key.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  if (ends_with("num_batches_tracked")) return false;
  const bool transposed = module == "reg3d" && (key == "conv7.0.weight" || key == "conv9.0.weight" || key == "conv11.0.weight");
  std::vector<float> out(n);
  for (int64_t i = 0; i < n; ++i) {
    const long long q = (static_cast<long long>(i) * i) % 9973;
    const double theta = (0.731 * static_cast<double>(i) + 0.117 * h) + 0.5 * static_cast<double>(q);
    const double v = std::sin(theta);
    double w;
    if (ends_with("running_mean")) {
      w = 0.05 * v;
    } else if (ends_with("running_var")) {
      w = 1.0 + 0.25 * (v + 1.0);
    } else if (ends_with("bias")) {
      w = 0.05 * v;
    } else if (t.dim() >= 2) {
      const double fan_in = transposed ? (static_cast<double>(n) / t.size(1)) / 8.0 : static_cast<double>(n) / t.size(0);
      w = (v * std::sqrt(3.0 / fan_in)) * SubmoduleGain(module);
    } else {
      w = 1.0 + 0.1 * v;  // BatchNorm weight
    }
    out[i] = static_cast<float>(w);
  }
  torch::NoGradGuard g;
  t.copy_(torch::from_blob(out.data(), t.sizes(), torch::kFloat));
  return true;
}

// Applies the rule to every parameter and buffer of the model's sub-modules.
inline void FillModel(net::MoveDepthModelImpl& model) {
  for (const auto& child : model.named_children()) {
    for (const auto& kv : child.value()->named_parameters(true)) FillClosedForm(child.key(), kv.key(), kv.value());
    for (const auto& kv : child.value()->named_buffers(true)) FillClosedForm(child.key(), kv.key(), kv.value());
  }
}

}  // namespace movedepth::testing
