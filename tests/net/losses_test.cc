// The fused photometric kernel equals the ATen composition of spec §3.1, value and gradient.
#include <gtest/gtest.h>

#include <cmath>

#include "losses.h"

namespace movedepth::net {
namespace {

double MaxRel(const torch::Tensor& a, const torch::Tensor& b) {
  return ((a - b).abs().max() / b.abs().max().clamp_min(1e-12)).item<double>();
}

struct Case {
  torch::Tensor pred, target, upstream;
};

// Images with structure (smooth ramps + noise), a prediction that is a perturbed copy (so that
// both the clamped and the unclamped SSIM regions occur), and a random upstream gradient.
Case MakeCase(int64_t b, int64_t c, int64_t h, int64_t w, uint64_t seed) {
  torch::manual_seed(seed);
  const torch::Tensor ramp = torch::linspace(0, 1, w).view({1, 1, 1, w}) * torch::linspace(0.2, 1, h).view({1, 1, h, 1});
  Case k;
  k.target = (0.6 * ramp + 0.4 * torch::rand({b, c, h, w})).clamp(0, 1);
  k.pred = (k.target + 0.2 * torch::randn({b, c, h, w})).clamp(0, 1);
  k.pred.index_put_({0, 0, 0, 0}, 0.0);  // flat corner windows too
  k.upstream = torch::rand({b, 1, h, w});
  return k;
}

TEST(Photometric, FusedEqualsReferenceValueAndGradient) {
  for (const auto& [sizes, w] : std::vector<std::pair<std::vector<int64_t>, double>>{
           {{2, 3, 24, 40}, 0.85}, {{1, 3, 7, 5}, 0.85}, {{3, 1, 2, 2}, 0.5}, {{2, 3, 16, 16}, 1.0}}) {
    const Case k = MakeCase(sizes[0], sizes[1], sizes[2], sizes[3], 11);
    torch::Tensor p1 = k.pred.clone().requires_grad_(true), p2 = k.pred.clone().requires_grad_(true);
    const torch::Tensor ref = PhotometricReference(p1, k.target, w);
    const torch::Tensor fused = PhotometricFused(p2, k.target, w);
    ASSERT_EQ(ref.sizes(), fused.sizes());
    EXPECT_LT(MaxRel(fused, ref), 1e-5) << c10::IntArrayRef(sizes) << " w " << w;
    (ref * k.upstream).sum().backward();
    (fused * k.upstream).sum().backward();
    EXPECT_LT(MaxRel(p2.grad(), p1.grad()), 1e-4) << c10::IntArrayRef(sizes) << " w " << w;
  }
}

TEST(Photometric, DispatchUsesTheFusedKernelOnlyWhereItApplies) {
  const Case k = MakeCase(1, 3, 8, 8, 5);
  // L1 only (weight 0) and a target that needs a gradient take the reference path: same values.
  EXPECT_LT(MaxRel(Photometric(k.pred, k.target, 0.0), PhotometricReference(k.pred, k.target, 0.0)), 1e-7);
  torch::Tensor t = k.target.clone().requires_grad_(true);
  const torch::Tensor both = Photometric(k.pred, t, 0.85);
  both.sum().backward();
  ASSERT_TRUE(t.grad().defined());
  EXPECT_GT(t.grad().abs().sum().item<double>(), 0.0);
  EXPECT_LT(MaxRel(Photometric(k.pred, k.target, 0.85), PhotometricReference(k.pred, k.target, 0.85)), 1e-5);
}

// Property: a target pixel p at depth d lands in the source at K (R d K^-1 p + t). The source is a
// smooth analytic image, so the warp must return that image's value at the projection.
TEST(Warp, KnownPoseAndDepthLineUp) {
  const int64_t h = 48, w = 96;
  const double fx = 80, fy = 78, cx = 47.5, cy = 23.5;
  auto image = [](double u, double v) { return 0.5 + 0.25 * std::sin(u / 7.0) + 0.2 * std::cos(v / 5.0 + u / 23.0); };
  torch::Tensor src = torch::empty({1, 1, h, w});
  for (int64_t y = 0; y < h; ++y)
    for (int64_t x = 0; x < w; ++x) src[0][0][y][x] = image(static_cast<double>(x), static_cast<double>(y));
  const torch::Tensor K = torch::tensor({{fx, 0.0, cx, 0.0}, {0.0, fy, cy, 0.0}, {0.0, 0.0, 1.0, 0.0}, {0.0, 0.0, 0.0, 1.0}},
                                        torch::kFloat).unsqueeze(0);
  const double yaw = 2.0 * M_PI / 180, depth = 8.0;
  const double R[3][3] = {{std::cos(yaw), 0, std::sin(yaw)}, {0, 1, 0}, {-std::sin(yaw), 0, std::cos(yaw)}};
  const double t[3] = {0.2, -0.05, -0.6};
  torch::Tensor T = torch::eye(4).unsqueeze(0);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) T[0][i][j] = R[i][j];
    T[0][i][3] = t[i];
  }
  const torch::Tensor d = torch::full({1, 1, h, w}, depth);
  const torch::Tensor out = WarpFromSource(src, d, K, torch::inverse(K), T);
  // The identity pose returns the source itself.
  EXPECT_LT((WarpFromSource(src, d, K, torch::inverse(K), torch::eye(4).unsqueeze(0)) - src).abs().max().item<double>(), 1e-5);
  int checked = 0;
  double worst = 0;
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) {
      const double ray[3] = {(x - cx) / fx * depth, (y - cy) / fy * depth, depth};
      double q[3];
      for (int i = 0; i < 3; ++i) q[i] = R[i][0] * ray[0] + R[i][1] * ray[1] + R[i][2] * ray[2] + t[i];
      const double u = fx * q[0] / q[2] + cx, v = fy * q[1] / q[2] + cy;
      if (u < 1 || v < 1 || u > w - 2 || v > h - 2) continue;
      worst = std::max(worst, std::abs(out[0][0][y][x].item<double>() - image(u, v)));
      ++checked;
    }
  }
  EXPECT_GT(checked, h * w / 2);
  EXPECT_LT(worst, 0.01);  // bilinear sampling of the smooth image
}

// The shift is the distance from each pixel to its projection: fx tx / d for a sideways step at
// constant depth, 0 at the focus of expansion of a forward step and growing away from it, and the
// same projection the warp samples at.
TEST(Warp, ReprojectionShiftIsTheParallax) {
  const int64_t h = 24, w = 40;
  const double fx = 50, fy = 48, cx = 19.5, cy = 11.5;
  const torch::Tensor K = torch::tensor({{fx, 0.0, cx, 0.0}, {0.0, fy, cy, 0.0}, {0.0, 0.0, 1.0, 0.0}, {0.0, 0.0, 0.0, 1.0}},
                                        torch::kFloat).unsqueeze(0);
  const torch::Tensor invK = torch::inverse(K);
  const double depth = 10.0;
  const torch::Tensor d = torch::full({1, 1, h, w}, depth);
  torch::Tensor side = torch::eye(4).unsqueeze(0);
  side[0][0][3] = 0.4;
  const torch::Tensor s = ReprojectionShift(d, K, invK, side);
  ASSERT_EQ(s.sizes(), (std::vector<int64_t>{1, 1, h, w}));
  EXPECT_LT((s - fx * 0.4 / depth).abs().max().item<double>(), 1e-4);
  EXPECT_LT(ReprojectionShift(d * 2, K, invK, side).max().item<double>(), s.min().item<double>() * 0.51);
  torch::Tensor ahead = torch::eye(4).unsqueeze(0);
  ahead[0][2][3] = -1.0;  // the source is 1 unit ahead: points come nearer, the image expands
  const torch::Tensor f = ReprojectionShift(d, K, invK, ahead);
  for (int64_t y : {0L, 5L, 20L}) {
    for (int64_t x : {0L, 13L, 39L}) {
      const double r = std::hypot(x - cx, y - cy);
      EXPECT_NEAR(f[0][0][y][x].item<double>(), r * (depth / (depth - 1.0) - 1.0), 1e-3) << x << "," << y;
    }
  }
  EXPECT_FALSE(ReprojectionShift(d.clone().requires_grad_(true), K, invK, ahead).requires_grad());
}

}  // namespace
}  // namespace movedepth::net
