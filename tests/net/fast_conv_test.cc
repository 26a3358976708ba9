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

}  // namespace
}  // namespace movedepth
