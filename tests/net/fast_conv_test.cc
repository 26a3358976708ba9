// The batch-1 oneDNN paths of the 3-D UNet equal ATen's conv3d / conv_transpose3d.
#include <gtest/gtest.h>

#include "networks.h"

namespace movedepth {
namespace {

double RelMax(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>() / b.abs().max().item<double>();
}

TEST(FastConv, Conv3dEqualsAten) {
  torch::manual_seed(1);
  torch::NoGradGuard g;
  for (int64_t stride : {1, 2}) {
    const torch::Tensor x = torch::randn({1, 8, 8, 12, 20}), w = torch::randn({16, 8, 3, 3, 3});
    const torch::Tensor ref = torch::conv3d(x, w, {}, stride, 1);
    const torch::Tensor fast = net::FastConv3d(x, w, stride, 1);
    ASSERT_EQ(fast.sizes(), ref.sizes());
    EXPECT_LT(RelMax(fast, ref), 1e-5) << "stride " << stride;
  }
}

TEST(FastConv, ConvTranspose3dEqualsAten) {
  torch::manual_seed(2);
  torch::NoGradGuard g;
  const torch::Tensor x = torch::randn({1, 16, 4, 6, 10}), w = torch::randn({16, 8, 3, 3, 3});  // in x out
  const torch::Tensor ref = torch::conv_transpose3d(x, w, {}, 2, 1, 1);
  const torch::Tensor fast = net::FastConvTranspose3dS2(x, w);
  ASSERT_EQ(fast.sizes(), ref.sizes());
  EXPECT_LT(RelMax(fast, ref), 1e-5);
}

// Training runs the sub-pixel form through autograd: outputs and the gradients of input and
// weight equal ATen's conv_transpose3d at a training batch.
TEST(FastConv, SubPixelConvTransposeTrainsLikeAten) {
  torch::manual_seed(3);
  const torch::Tensor x0 = torch::randn({3, 16, 4, 6, 10}), w0 = torch::randn({16, 8, 3, 3, 3});
  const torch::Tensor g = torch::randn({3, 8, 8, 12, 20});
  torch::Tensor x1 = x0.clone().requires_grad_(true), w1 = w0.clone().requires_grad_(true);
  torch::Tensor x2 = x0.clone().requires_grad_(true), w2 = w0.clone().requires_grad_(true);
  const torch::Tensor ref = torch::conv_transpose3d(x1, w1, {}, 2, 1, 1);
  const torch::Tensor sub = net::SubPixelConvTranspose3dS2(x2, w2, false);
  ASSERT_EQ(sub.sizes(), ref.sizes());
  EXPECT_LT(RelMax(sub, ref), 1e-5);
  (ref * g).sum().backward();
  (sub * g).sum().backward();
  EXPECT_LT(RelMax(x2.grad(), x1.grad()), 1e-5);
  EXPECT_LT(RelMax(w2.grad(), w1.grad()), 1e-5);
}

}  // namespace
}  // namespace movedepth
