// The monocular disparity's linear tail (ModelProfile::disparity_linear_above): the sigmoid up to c,
// its tangent above. It must equal the sigmoid below c, continue it in value and slope, let the depth
// go below the profile's min_depth where the sigmoid cannot, and travel with the checkpoint.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "checkpoint.h"
#include "movedepth_model.h"
#include "networks.h"
#include "test_util.h"

namespace movedepth {
namespace {

TEST(DisparityTail, EqualsTheSigmoidBelowAndItsTangentAbove) {
  for (const double c : {0.6, 0.9, 0.99}) {
    SCOPED_TRACE("c = " + std::to_string(c));
    const double zc = std::log(c / (1 - c)), slope = c * (1 - c);
    torch::Tensor z = torch::linspace(-10, 12, 4401, torch::kDouble).requires_grad_(true);
    torch::Tensor y = net::SigmoidWithLinearTail(z, c);
    y.sum().backward();
    const torch::Tensor s = torch::sigmoid(z.detach());
    const torch::Tensor below = z.detach() <= zc, above = ~below;
    ASSERT_GT(below.sum().item<int64_t>(), 100);
    ASSERT_GT(above.sum().item<int64_t>(), 100);
    EXPECT_TRUE(torch::equal(y.detach().masked_select(below), s.masked_select(below)));
    const torch::Tensor line = c + slope * (z.detach() - zc);
    EXPECT_LT((y.detach() - line).masked_select(above).abs().max().item<double>(), 1e-12);
    // The tangent lies above the (concave there) sigmoid and passes 1: disparity beyond the sigmoid's range.
    EXPECT_TRUE((y.detach().masked_select(above) >= s.masked_select(above)).all().item<bool>());
    EXPECT_GT(y.detach()[-1].item<double>(), 1.0);
    // Gradient: the sigmoid's below, the slope above; continuous at z_c.
    const torch::Tensor g = z.grad();
    EXPECT_LT((g - s * (1 - s)).masked_select(below).abs().max().item<double>(), 1e-12);
    EXPECT_LT((g - slope).masked_select(above).abs().max().item<double>(), 1e-12);
    const double eps = 1e-7;
    torch::Tensor edge = torch::tensor({zc - eps, zc + eps}, torch::kDouble);
    torch::Tensor ye = net::SigmoidWithLinearTail(edge, c);
    EXPECT_NEAR(ye[0].item<double>(), ye[1].item<double>(), 1e-6);
  }
}

// The shipped model with its last disparity convolution's bias raised, so that much of the frame
// saturates the sigmoid: with the tail the depth goes below min_depth there and equals the plain
// model's wherever the sigmoid stays below c.
TEST(DisparityTail, LetsTheMonocularDepthBelowTheFloor) {
  const std::string root = MOVEDEPTH_SOURCE_DIR;
  auto loaded = net::LoadCheckpoint(root + "/data_samples/model_lite.ckpt");
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  net::MoveDepthModel model = *loaded;
  model->eval();
  const ModelProfile p = model->profile();
  ASSERT_EQ(p.disparity_linear_above, 0.0);
  cv::Mat bgr = cv::imread(root + "/data_samples/sample_drive/synth_sync/image_02/data/0000000010.png");
  ASSERT_FALSE(bgr.empty());
  cv::resize(bgr, bgr, cv::Size(p.width, p.height), 0, 0, cv::INTER_AREA);
  cv::cvtColor(bgr, bgr, cv::COLOR_BGR2RGB);
  const torch::Tensor img = torch::from_blob(bgr.data, {1, p.height, p.width, 3}, torch::kUInt8)
                                .permute({0, 3, 1, 2})
                                .to(torch::kFloat) /
                            255.0f;
  torch::NoGradGuard no_grad;
  bool raised = false;
  for (const auto& kv : model->mono_depth->named_parameters()) {
    if (kv.key() == "decoder.10.conv.bias") kv.value().add_(2.5), raised = true;  // the full-resolution head
  }
  ASSERT_TRUE(raised);
  const double c = 0.9;
  const torch::Tensor plain = model->MonoForward(img)[0];
  model->set_disparity_linear_above(c);
  EXPECT_EQ(model->profile().disparity_linear_above, c);
  const torch::Tensor tail = model->MonoForward(img)[0];
  const torch::Tensor under = plain <= c;
  ASSERT_GT(under.sum().item<int64_t>(), 0);
  ASSERT_GT((~under).sum().item<int64_t>(), plain.numel() / 10);
  EXPECT_TRUE(torch::equal(tail.masked_select(under), plain.masked_select(under)));
  const torch::Tensor d_plain = net::DispToDepth(plain, p.min_depth, p.max_depth);
  const torch::Tensor d_tail = net::DispToDepth(tail, p.min_depth, p.max_depth);
  EXPECT_GE(d_plain.min().item<double>(), p.min_depth * (1 - 1e-6));
  const double below_floor = (d_tail < p.min_depth).to(torch::kDouble).mean().item<double>();
  std::printf("pixels in the tail %.1f %%, depth below min_depth %.1f %%, nearest %.4f units (floor %.2f)\n",
              100.0 * (~under).to(torch::kDouble).mean().item<double>(), 100.0 * below_floor,
              d_tail.min().item<double>(), p.min_depth);
  EXPECT_GT(below_floor, 0.01);
  EXPECT_TRUE((d_tail <= d_plain * (1 + 1e-6)).all().item<bool>());
}

TEST(DisparityTail, TravelsWithTheProfileAndTheCheckpoint) {
  ModelProfile p = BuiltinModelProfile("lite").value();
  EXPECT_EQ(ModelProfileToYaml(p).find("disparity_linear_above"), std::string::npos);  // not written when off
  p.disparity_linear_above = 0.9;
  auto back = ParseModelProfile(ModelProfileToYaml(p), "test");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->disparity_linear_above, 0.9);
  for (const double bad : {0.3, 1.0}) {
    ModelProfile q = p;
    q.disparity_linear_above = bad;
    const Status s = q.Validate("test");
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find("disparity_linear_above"), std::string::npos) << s.message();
  }
  testing::TempDir dir;
  torch::manual_seed(5);
  net::MoveDepthModel m(p);
  ASSERT_TRUE(net::SaveCheckpoint(dir / "t.ckpt", *m, false).ok());
  auto l = net::LoadCheckpoint(dir / "t.ckpt");
  ASSERT_TRUE(l.ok()) << l.status().message();
  EXPECT_EQ((*l)->profile().disparity_linear_above, 0.9);
}

}  // namespace
}  // namespace movedepth
