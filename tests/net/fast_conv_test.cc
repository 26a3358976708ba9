// The batch-1 oneDNN paths of the 3-D UNet equal ATen's conv3d / conv_transpose3d.
#include <gtest/gtest.h>

#include <functional>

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
  const torch::Tensor fast = net::SubPixelConvTranspose3dS2(x, w, /*onednn=*/true);
  ASSERT_EQ(fast.sizes(), ref.sizes());
  EXPECT_LT(RelMax(fast, ref), 1e-5);
}

using ConvFn = std::function<torch::Tensor(const torch::Tensor&, const torch::Tensor&)>;

// `fast` equals `ref` on (x0, w0): the output (also its first and last depth planes, where the
// kernels are cut), and the gradients of input and weight for the upstream gradient g.
void ExpectSameOutputAndGradients(const ConvFn& ref_fn, const ConvFn& fast_fn, const torch::Tensor& x0,
                                  const torch::Tensor& w0, const torch::Tensor& g) {
  torch::Tensor x1 = x0.clone().requires_grad_(true), w1 = w0.clone().requires_grad_(true);
  torch::Tensor x2 = x0.clone().requires_grad_(true), w2 = w0.clone().requires_grad_(true);
  const torch::Tensor ref = ref_fn(x1, w1), fast = fast_fn(x2, w2);
  ASSERT_EQ(fast.sizes(), ref.sizes());
  EXPECT_LT(RelMax(fast, ref), 1e-5);
  const int64_t last = ref.size(2) - 1;
  EXPECT_LT(RelMax(fast.select(2, 0), ref.select(2, 0)), 1e-5);
  EXPECT_LT(RelMax(fast.select(2, last), ref.select(2, last)), 1e-5);
  (ref * g).sum().backward();
  (fast * g).sum().backward();
  EXPECT_LT(RelMax(x2.grad(), x1.grad()), 1e-5);
  EXPECT_LT(RelMax(w2.grad(), w1.grad()), 1e-5);
}

// Training runs the sub-pixel form through autograd: outputs and the gradients of input and
// weight equal ATen's conv_transpose3d at a training batch.
TEST(FastConv, SubPixelConvTransposeTrainsLikeAten) {
  torch::manual_seed(3);
  ExpectSameOutputAndGradients(
      [](const torch::Tensor& x, const torch::Tensor& w) { return torch::conv_transpose3d(x, w, {}, 2, 1, 1); },
      [](const torch::Tensor& x, const torch::Tensor& w) { return net::SubPixelConvTranspose3dS2(x, w, false); },
      torch::randn({3, 16, 4, 6, 10}), torch::randn({16, 8, 3, 3, 3}), torch::randn({3, 8, 8, 12, 20}));
}

// The depth-folded form of the probability head equals conv3d, outputs and both gradients.
TEST(FastConv, DepthFoldedConv3dEqualsAten) {
  torch::manual_seed(4);
  for (int64_t out_channels : {1, 2}) {
    SCOPED_TRACE(out_channels);
    ExpectSameOutputAndGradients(
        [](const torch::Tensor& x, const torch::Tensor& w) { return torch::conv3d(x, w, {}, 1, 1); },
        [](const torch::Tensor& x, const torch::Tensor& w) { return net::DepthFoldedConv3d(x, w); },
        torch::randn({2, 8, 6, 5, 7}), torch::randn({out_channels, 8, 3, 3, 3}), torch::randn({2, out_channels, 6, 5, 7}));
  }
}

// Training's float64 verification mode runs both forms in double precision.
TEST(FastConv, SubPixelAndFoldedFormsRunInDouble) {
  torch::manual_seed(5);
  // As that mode does: float64 the default dtype too (restored at the end).
  struct DefaultDtype {
    caffe2::TypeMeta saved = torch::get_default_dtype();
    DefaultDtype() { torch::set_default_dtype(caffe2::TypeMeta::Make<double>()); }
    ~DefaultDtype() { torch::set_default_dtype(saved); }
  } f64_default;
  const auto f64 = torch::TensorOptions().dtype(torch::kFloat64);
  const torch::Tensor x = torch::randn({2, 8, 4, 6, 10}, f64), wt = torch::randn({8, 4, 3, 3, 3}, f64);
  const torch::Tensor up = net::SubPixelConvTranspose3dS2(x, wt, false);
  EXPECT_EQ(up.scalar_type(), torch::kFloat64);
  EXPECT_LT(RelMax(up, torch::conv_transpose3d(x, wt, {}, 2, 1, 1)), 1e-12);
  const torch::Tensor wp = torch::randn({1, 8, 3, 3, 3}, f64);
  const torch::Tensor head = net::DepthFoldedConv3d(x, wp);
  EXPECT_EQ(head.scalar_type(), torch::kFloat64);
  EXPECT_LT(RelMax(head, torch::conv3d(x, wp, {}, 1, 1)), 1e-12);
}

}  // namespace
}  // namespace movedepth
