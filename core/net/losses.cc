#include "losses.h"

namespace movedepth::net {

namespace F = torch::nn::functional;
using torch::indexing::None;
using torch::indexing::Slice;

torch::Tensor SsimTerm(const torch::Tensor& x0, const torch::Tensor& y0) {
  const auto pad = F::PadFuncOptions({1, 1, 1, 1}).mode(torch::kReflect);
  const torch::Tensor x = F::pad(x0, pad), y = F::pad(y0, pad);
  auto pool = [](const torch::Tensor& t) { return F::avg_pool2d(t, F::AvgPool2dFuncOptions(3).stride(1)); };
  const torch::Tensor mu_x = pool(x), mu_y = pool(y);
  const torch::Tensor sigma_x = pool(x * x) - mu_x * mu_x;
  const torch::Tensor sigma_y = pool(y * y) - mu_y * mu_y;
  const torch::Tensor sigma_xy = pool(x * y) - mu_x * mu_y;
  constexpr double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
  const torch::Tensor n = (2 * mu_x * mu_y + c1) * (2 * sigma_xy + c2);
  const torch::Tensor d = (mu_x * mu_x + mu_y * mu_y + c1) * (sigma_x + sigma_y + c2);
  return torch::clamp((1 - n / d) / 2, 0, 1);
}

torch::Tensor Photometric(const torch::Tensor& pred, const torch::Tensor& target, double w) {
  if (w > 0 && pred.device().is_cpu() && pred.scalar_type() == torch::kFloat && target.scalar_type() == torch::kFloat &&
      !target.requires_grad() && pred.sizes() == target.sizes() && pred.size(2) > 1 && pred.size(3) > 1) {
    return PhotometricFused(pred, target, w);
  }
  return PhotometricReference(pred, target, w);
}

torch::Tensor PhotometricReference(const torch::Tensor& pred, const torch::Tensor& target, double w) {
  const torch::Tensor l1 = (pred - target).abs().mean(1, true);
  if (w <= 0) return l1;
  return w * SsimTerm(pred, target).mean(1, true) + (1 - w) * l1;
}

torch::Tensor Smoothness(const torch::Tensor& disp, const torch::Tensor& img) {
  const torch::Tensor d = disp / (disp.mean({2, 3}, true) + 1e-7);
  const torch::Tensor dx = (d.index({"...", Slice(), Slice(0, -1)}) - d.index({"...", Slice(), Slice(1, None)})).abs();
  const torch::Tensor dy = (d.index({"...", Slice(0, -1), Slice()}) - d.index({"...", Slice(1, None), Slice()})).abs();
  const torch::Tensor ix = (img.index({"...", Slice(), Slice(0, -1)}) - img.index({"...", Slice(), Slice(1, None)})).abs().mean(1, true);
  const torch::Tensor iy = (img.index({"...", Slice(0, -1), Slice()}) - img.index({"...", Slice(1, None), Slice()})).abs().mean(1, true);
  return (dx * torch::exp(-ix)).mean() + (dy * torch::exp(-iy)).mean();
}

namespace {

// The source pixel (u, v) of every target pixel: B x H x W x 2.
torch::Tensor ProjectToSource(const torch::Tensor& depth, const torch::Tensor& K, const torch::Tensor& invK,
                              const torch::Tensor& src_from_tgt) {
  const int64_t b = depth.size(0), h = depth.size(2), w = depth.size(3);
  const auto opts = depth.options().requires_grad(false);
  const torch::Tensor ys = torch::arange(h, opts).view({h, 1}).expand({h, w});
  const torch::Tensor xs = torch::arange(w, opts).view({1, w}).expand({h, w});
  const torch::Tensor pix = torch::stack({xs.reshape(-1), ys.reshape(-1), torch::ones({h * w}, opts)}, 0).unsqueeze(0);
  // P [d invK pix; 1] = (P_3x3 invK) pix d + P_t: one small matrix product over the pixels.
  const torch::Tensor p = torch::matmul(K, src_from_tgt).index({Slice(), Slice(0, 3), Slice()});
  const torch::Tensor m = torch::matmul(p.index({Slice(), Slice(), Slice(0, 3)}), invK.index({Slice(), Slice(0, 3), Slice(0, 3)}));
  const torch::Tensor c = torch::matmul(m, pix) * depth.view({b, 1, -1}) + p.index({Slice(), Slice(), Slice(3, 4)});
  const torch::Tensor uv = c.index({Slice(), Slice(0, 2)}) / (c.index({Slice(), Slice(2, 3)}) + 1e-7);
  return uv.view({b, 2, h, w}).permute({0, 2, 3, 1});
}

}  // namespace

torch::Tensor WarpFromSource(const torch::Tensor& source, const torch::Tensor& depth, const torch::Tensor& K,
                             const torch::Tensor& invK, const torch::Tensor& src_from_tgt) {
  const int64_t h = depth.size(2), w = depth.size(3);
  const torch::Tensor uv = ProjectToSource(depth, K, invK, src_from_tgt);
  const torch::Tensor scale = torch::tensor({2.0f / (w - 1), 2.0f / (h - 1)}, depth.options().requires_grad(false)).view({1, 1, 1, 2});
  const torch::Tensor grid = uv * scale - 1;
  return F::grid_sample(source, grid,
                        F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kBorder).align_corners(true));
}

torch::Tensor ReprojectionShift(const torch::Tensor& depth, const torch::Tensor& K, const torch::Tensor& invK,
                                const torch::Tensor& src_from_tgt) {
  torch::NoGradGuard no_grad;
  const int64_t h = depth.size(2), w = depth.size(3);
  const auto opts = depth.options().requires_grad(false);
  const torch::Tensor uv = ProjectToSource(depth.detach(), K.detach(), invK.detach(), src_from_tgt.detach());
  const torch::Tensor xy = torch::stack({torch::arange(w, opts).view({1, w}).expand({h, w}),
                                         torch::arange(h, opts).view({h, 1}).expand({h, w})}, -1).unsqueeze(0);
  return (uv - xy).norm(2, {3}).unsqueeze(1);
}

}  // namespace movedepth::net
