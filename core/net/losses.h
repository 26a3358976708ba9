// Internal: the self-supervised losses (spec §3.1).
#pragma once

#include <torch/torch.h>

namespace movedepth::net {

// clamp((1 - SSIM) / 2, 0, 1) per pixel and channel, 3x3 windows, reflection padding.
torch::Tensor SsimTerm(const torch::Tensor& x, const torch::Tensor& y);
// ssim_weight * mean_c(SSIM term) + (1 - ssim_weight) * mean_c(|x - y|): B x 1 x H x W.
// On CPU float tensors whose target needs no gradient this is PhotometricFused; otherwise (and
// always in PhotometricReference) the ATen composition.
torch::Tensor Photometric(const torch::Tensor& pred, const torch::Tensor& target, double ssim_weight);
torch::Tensor PhotometricReference(const torch::Tensor& pred, const torch::Tensor& target, double ssim_weight);
// The same as one fused kernel with an analytic gradient for `pred` (photometric_fused.cc); no
// gradient for `target`. CPU, float32.
torch::Tensor PhotometricFused(const torch::Tensor& pred, const torch::Tensor& target, double ssim_weight);
// Edge-aware smoothness of mean-normalised disparity.
torch::Tensor Smoothness(const torch::Tensor& disp, const torch::Tensor& image);
// Samples `source` (B x C x H x W) at the projection of every target pixel with depth `depth`
// (B x 1 x H x W) through source_from_target (B x 4 x 4), bilinear, border padding.
torch::Tensor WarpFromSource(const torch::Tensor& source, const torch::Tensor& depth, const torch::Tensor& K,
                             const torch::Tensor& invK, const torch::Tensor& source_from_target);
// How far each target pixel moves (pixels, B x 1 x H x W, no gradient) when projected into the
// source with depth `depth` through source_from_target: the parallax the warp gives that pixel.
torch::Tensor ReprojectionShift(const torch::Tensor& depth, const torch::Tensor& K, const torch::Tensor& invK,
                                const torch::Tensor& source_from_target);

}  // namespace movedepth::net
