#include "networks.h"

#include "distributed.h"

#include <cmath>

namespace movedepth::net {

namespace F = torch::nn::functional;

namespace {
int Scaled(int c, double width) { return std::max(4, static_cast<int>(std::lround(c * width))); }
torch::nn::Conv2d Conv(int in, int out, int k, int stride, int pad, bool bias) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(bias));
}
SyncBatchNorm Bn(int c) {
  return SyncBatchNorm(c, 2);
}
}  // namespace

// ---------------------------------------------------------------------------------------------
ResNetBlockImpl::ResNetBlockImpl(int in, int planes, int stride, bool bneck, int width_out)
    : bottleneck(bneck) {
  if (!bottleneck) {
    conv1 = register_module("conv1", Conv(in, planes, 3, stride, 1, false));
    bn1 = register_module("bn1", Bn(planes));
    conv2 = register_module("conv2", Conv(planes, planes, 3, 1, 1, false));
    bn2 = register_module("bn2", Bn(planes));
  } else {
    conv1 = register_module("conv1", Conv(in, planes, 1, 1, 0, false));
    bn1 = register_module("bn1", Bn(planes));
    conv2 = register_module("conv2", Conv(planes, planes, 3, stride, 1, false));
    bn2 = register_module("bn2", Bn(planes));
    conv3 = register_module("conv3", Conv(planes, width_out, 1, 1, 0, false));
    bn3 = register_module("bn3", Bn(width_out));
  }
  const int out = bottleneck ? width_out : planes;
  if (stride != 1 || in != out) {
    downsample = register_module("downsample", torch::nn::Sequential(Conv(in, out, 1, stride, 0, false), Bn(out)));
  }
}

torch::Tensor ResNetBlockImpl::forward(torch::Tensor x) {
  torch::Tensor identity = downsample ? downsample->forward(x) : x;
  torch::Tensor y = torch::relu(bn1(conv1(x)));
  y = bn2(conv2(y));
  if (bottleneck) y = bn3(conv3(torch::relu(y)));
  return torch::relu(y + identity);
}

ResNetImpl::ResNetImpl(int layers, int num_input_images, double width) {
  TORCH_CHECK(layers == 18 || layers == 50, "ResNet layers must be 18 or 50");
  const bool bneck = layers == 50;
  const int blocks[4] = {2, 2, 2, 2};
  const int blocks50[4] = {3, 4, 6, 3};
  const int c0 = Scaled(64, width);
  conv1 = register_module("conv1", Conv(3 * num_input_images, c0, 7, 2, 3, false));
  bn1 = register_module("bn1", Bn(c0));
  num_ch_enc.push_back(c0);
  int in = c0;
  torch::nn::Sequential* stages[4] = {&layer1, &layer2, &layer3, &layer4};
  for (int s = 0; s < 4; ++s) {
    const int planes = Scaled(64 << s, width);
    const int out = bneck ? planes * 4 : planes;
    torch::nn::Sequential seq;
    for (int b = 0; b < (bneck ? blocks50[s] : blocks[s]); ++b) {
      seq->push_back(ResNetBlock(in, planes, (b == 0 && s > 0) ? 2 : 1, bneck, out));
      in = out;
    }
    *stages[s] = register_module("layer" + std::to_string(s + 1), seq);
    num_ch_enc.push_back(out);
  }
}

ResnetEncoderImpl::ResnetEncoderImpl(int layers, int num_input_images, double width) {
  encoder = register_module("encoder", ResNet(layers, num_input_images, width));
}

std::vector<torch::Tensor> ResnetEncoderImpl::forward(torch::Tensor x) {
  x = (x - 0.45) / 0.225;
  std::vector<torch::Tensor> f;
  f.push_back(torch::relu(encoder->bn1(encoder->conv1(x))));
  f.push_back(encoder->layer1->forward(F::max_pool2d(f[0], F::MaxPool2dFuncOptions(3).stride(2).padding(1))));
  f.push_back(encoder->layer2->forward(f[1]));
  f.push_back(encoder->layer3->forward(f[2]));
  f.push_back(encoder->layer4->forward(f[3]));
  return f;
}

// ---------------------------------------------------------------------------------------------
Conv3x3Impl::Conv3x3Impl(int in, int out) {
  pad = register_module("pad", torch::nn::ReflectionPad2d(1));
  conv = register_module("conv", Conv(in, out, 3, 1, 0, true));
}
torch::Tensor Conv3x3Impl::forward(torch::Tensor x) { return conv(pad(x)); }

ConvBlockImpl::ConvBlockImpl(int in, int out) { conv = register_module("conv", Conv3x3(in, out)); }
torch::Tensor ConvBlockImpl::forward(torch::Tensor x) { return F::elu(conv(x)); }

torch::Tensor SigmoidWithLinearTail(const torch::Tensor& z, double c) {
  const double zc = std::log(c / (1 - c));
  return torch::where(z > zc, c + c * (1 - c) * (z - zc), torch::sigmoid(z));
}

DepthDecoderImpl::DepthDecoderImpl(const std::vector<int64_t>& enc, double width) {
  for (int c : {16, 32, 64, 128, 256}) num_ch_dec.push_back(Scaled(c, width));
  decoder = register_module("decoder", torch::nn::ModuleList());
  for (int i = 4; i >= 0; --i) {
    const int64_t in0 = i == 4 ? enc[4] : num_ch_dec[i + 1];
    decoder->push_back(ConvBlock(in0, num_ch_dec[i]));
    const int64_t in1 = num_ch_dec[i] + (i > 0 ? enc[i - 1] : 0);
    decoder->push_back(ConvBlock(in1, num_ch_dec[i]));
  }
  for (int s = 0; s < 4; ++s) decoder->push_back(Conv3x3(num_ch_dec[s], 1));
}

std::vector<torch::Tensor> DepthDecoderImpl::forward(const std::vector<torch::Tensor>& f, double linear_above) {
  std::vector<torch::Tensor> disp(4);
  torch::Tensor x = f[4];
  int k = 0;
  for (int i = 4; i >= 0; --i) {
    x = decoder[k++]->as<ConvBlock>()->forward(x);
    x = F::interpolate(x, F::InterpolateFuncOptions().scale_factor(std::vector<double>{2, 2}).mode(torch::kNearest));
    if (i > 0) x = torch::cat({x, f[i - 1]}, 1);
    x = decoder[k++]->as<ConvBlock>()->forward(x);
    if (i < 4) {
      const torch::Tensor z = decoder[10 + i]->as<Conv3x3>()->forward(x);
      disp[i] = linear_above > 0 ? SigmoidWithLinearTail(z, linear_above) : torch::sigmoid(z);
    }
  }
  return disp;
}

// ---------------------------------------------------------------------------------------------
PoseDecoderImpl::PoseDecoderImpl(int64_t enc_channels, double width) {
  const int c = Scaled(256, width);
  net = register_module("net", torch::nn::ModuleList());
  net->push_back(Conv(enc_channels, c, 1, 1, 0, true));
  net->push_back(Conv(c, c, 3, 1, 1, true));
  net->push_back(Conv(c, c, 3, 1, 1, true));
  net->push_back(Conv(c, 12, 1, 1, 0, true));
}

torch::Tensor PoseDecoderImpl::forward(const torch::Tensor& f4) {
  torch::Tensor x = torch::relu(net[0]->as<torch::nn::Conv2d>()->forward(f4));
  x = torch::relu(net[1]->as<torch::nn::Conv2d>()->forward(x));
  x = torch::relu(net[2]->as<torch::nn::Conv2d>()->forward(x));
  x = net[3]->as<torch::nn::Conv2d>()->forward(x);
  x = x.mean(3).mean(2);
  x = 0.01 * x.view({-1, 2, 1, 6});
  return x.select(1, 0).select(1, 0);  // B x 6, slot 0
}

// ---------------------------------------------------------------------------------------------
ConvBnReLUImpl::ConvBnReLUImpl(int in, int out, int k, int stride) {
  conv = register_module("conv", Conv(in, out, k, stride, k / 2, false));
  bn = register_module("bn", Bn(out));
}
torch::Tensor ConvBnReLUImpl::forward(torch::Tensor x) { return torch::relu(bn(conv(x))); }

Fpn4Impl::Fpn4Impl(int b) {
  conv0 = register_module("conv0", torch::nn::Sequential(ConvBnReLU(3, b, 3, 1), ConvBnReLU(b, b, 3, 1)));
  conv1 = register_module("conv1", torch::nn::Sequential(ConvBnReLU(b, 2 * b, 5, 2), ConvBnReLU(2 * b, 2 * b, 3, 1),
                                                         ConvBnReLU(2 * b, 2 * b, 3, 1)));
  conv2 = register_module("conv2", torch::nn::Sequential(ConvBnReLU(2 * b, 4 * b, 5, 2), ConvBnReLU(4 * b, 4 * b, 3, 1),
                                                         ConvBnReLU(4 * b, 4 * b, 3, 1)));
  conv3 = register_module("conv3", torch::nn::Sequential(ConvBnReLU(4 * b, 8 * b, 5, 2), ConvBnReLU(8 * b, 8 * b, 3, 1),
                                                         ConvBnReLU(8 * b, 8 * b, 3, 1)));
  inner1 = register_module("inner1", Conv(4 * b, 8 * b, 1, 1, 0, true));
  out = register_module("out", Conv(8 * b, 4 * b, 3, 1, 1, false));
}

std::pair<torch::Tensor, torch::Tensor> Fpn4Impl::forward(const torch::Tensor& x) {
  const torch::Tensor c2 = conv2->forward(conv1->forward(conv0->forward(x)));
  const torch::Tensor c3 = conv3->forward(c2);
  torch::Tensor merged = F::interpolate(c3, F::InterpolateFuncOptions()
                                                .scale_factor(std::vector<double>{2, 2})
                                                .mode(torch::kBilinear)
                                                .align_corners(true)) +
                         inner1(c2);
  return {out(merged), c2};
}

// ---------------------------------------------------------------------------------------------
ConvBnReLU3dImpl::ConvBnReLU3dImpl(int in, int out, int stride) {
  conv = register_module("conv", torch::nn::Conv3d(torch::nn::Conv3dOptions(in, out, 3).stride(stride).padding(1).bias(false)));
  bn = register_module("bn", SyncBatchNorm(out, 3));
}

torch::Tensor ConvBnReLU3dImpl::forward(torch::Tensor x, bool fast) {
  const int64_t stride = conv->options.stride()->at(0);
  torch::Tensor y = fast ? FastConv3d(x, conv->weight, stride, 1) : conv(x);
  return torch::relu(bn(y));
}

namespace {
torch::nn::Sequential Up3d(int in, int out) {
  return torch::nn::Sequential(
      torch::nn::ConvTranspose3d(torch::nn::ConvTranspose3dOptions(in, out, 3).stride(2).padding(1).output_padding(1).bias(false)),
      SyncBatchNorm(out, 3), torch::nn::ReLU());
}
// The transposed convolution always runs in its sub-pixel form (one stride-1 convolution): ATen
// sends conv_transpose3d to its slow single-threaded kernel, forward and backward, at any batch.
torch::Tensor RunUp(torch::nn::Sequential s, const torch::Tensor& x, bool fast) {
  auto ct = s[0]->as<torch::nn::ConvTranspose3d>();
  return torch::relu(s[1]->as<SyncBatchNorm>()->forward(SubPixelConvTranspose3dS2(x, ct->weight, fast)));
}
}  // namespace

Reg3dImpl::Reg3dImpl(int in, int b) {
  conv0 = register_module("conv0", ConvBnReLU3d(in, b, 1));
  conv1 = register_module("conv1", ConvBnReLU3d(b, 2 * b, 2));
  conv2 = register_module("conv2", ConvBnReLU3d(2 * b, 2 * b, 1));
  conv3 = register_module("conv3", ConvBnReLU3d(2 * b, 4 * b, 2));
  conv4 = register_module("conv4", ConvBnReLU3d(4 * b, 4 * b, 1));
  conv5 = register_module("conv5", ConvBnReLU3d(4 * b, 8 * b, 2));
  conv6 = register_module("conv6", ConvBnReLU3d(8 * b, 8 * b, 1));
  conv7 = register_module("conv7", Up3d(8 * b, 4 * b));
  conv9 = register_module("conv9", Up3d(4 * b, 2 * b));
  conv11 = register_module("conv11", Up3d(2 * b, b));
  prob = register_module("prob", torch::nn::Conv3d(torch::nn::Conv3dOptions(b, 1, 3).stride(1).padding(1).bias(false)));
}

torch::Tensor Reg3dImpl::forward(const torch::Tensor& x, bool fast) {
  fast = fast && x.size(0) == 1 && !x.requires_grad() && !torch::GradMode::is_enabled();
  const torch::Tensor c0 = conv0->forward(x, fast);
  const torch::Tensor c2 = conv2->forward(conv1->forward(c0, fast), fast);
  const torch::Tensor c4 = conv4->forward(conv3->forward(c2, fast), fast);
  torch::Tensor y = conv6->forward(conv5->forward(c4, fast), fast);
  y = c4 + RunUp(conv7, y, fast);
  y = c2 + RunUp(conv9, y, fast);
  y = c0 + RunUp(conv11, y, fast);
  // The one-channel head through the depth-folded 2-D convolution when training (forward and
  // backward at batch 4 2.5-2.9x faster, net_bench BM_ProbHead) and in the fast path; the ATen path
  // keeps conv3d (the parity baseline).
  if (fast || torch::GradMode::is_enabled()) {
    y = DepthFoldedConv3d(y, prob->weight);
  } else {
    y = prob(y);
  }
  return y.squeeze(1);
}

// ---------------------------------------------------------------------------------------------
ConvexUpsampleImpl::ConvexUpsampleImpl(int feature_dim, int f) : factor(f) {
  upsample_mask = register_module(
      "upsample_mask", torch::nn::Sequential(Conv(feature_dim, 64, 3, 1, 1, false), torch::nn::ReLU(),
                                             Conv(64, 9 * f * f, 1, 1, 0, false)));
}

torch::Tensor ConvexUpsampleImpl::forward(const torch::Tensor& depth, const torch::Tensor& context) {
  const int64_t b = depth.size(0), h = depth.size(1), w = depth.size(2);
  torch::Tensor mask = upsample_mask->forward(context).view({b, 1, 9, factor, factor, h, w});
  mask = torch::softmax(mask, 2);
  torch::Tensor nb = F::unfold(depth.unsqueeze(1), F::UnfoldFuncOptions({3, 3}).padding(1));
  nb = nb.view({b, 1, 9, 1, 1, h, w});
  torch::Tensor up = (mask * nb).sum(2);                   // b x 1 x f x f x h x w
  up = up.permute({0, 1, 4, 2, 5, 3});                     // b x 1 x h x f x w x f
  return up.reshape({b, factor * h, factor * w});
}

// ---------------------------------------------------------------------------------------------
UncertNetImpl::UncertNetImpl() {
  conv1 = register_module("conv1", torch::nn::Sequential(Conv(1, 8, 3, 1, 1, false), Bn(8), torch::nn::ReLU()));
  conv2 = register_module("conv2", torch::nn::Sequential(Conv(8, 8, 3, 1, 1, false), Bn(8), torch::nn::ReLU()));
  head_convs = register_module("head_convs", Conv(8, 1, 3, 1, 1, false));
}

torch::Tensor UncertNetImpl::forward(const torch::Tensor& e) {
  torch::Tensor x = conv2->forward(conv1->forward(e));
  return torch::sigmoid(head_convs(x + e));
}

// ---------------------------------------------------------------------------------------------
torch::Tensor FastConv3d(const torch::Tensor& x, const torch::Tensor& weight, int64_t stride,
                         int64_t padding) {
  return at::mkldnn_convolution(x.contiguous(), weight.contiguous(), c10::nullopt,
                                {padding, padding, padding}, {stride, stride, stride}, {1, 1, 1}, 1);
}

namespace {
torch::Tensor SubPixelKernel3d(const torch::Tensor& weight) {
  // Sub-pixel form of ConvTranspose3d(k 3, stride 2, pad 1, output_pad 1): along each axis an even
  // output 2m takes tap 1 at input m; an odd output 2m+1 takes tap 2 at m and tap 0 at m+1. So
  // every output parity class (pd, ph, pw) is a stride-1 2x2x2 convolution over inputs m, m+1.
  // taps[p][o][k] = 1 where parity p at input offset o uses kernel tap k.
  const torch::Tensor taps = torch::tensor({0.f, 1.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 1.f, 1.f, 0.f, 0.f}, weight.options())
                                 .view({2, 2, 3});
  const torch::Tensor wt = weight.transpose(0, 1);  // out x in x 3 x 3 x 3
  // (pd, ph, pw, out, in, od, oh, ow)
  const torch::Tensor k = torch::einsum("adx,bey,cfz,oixyz->abcoidef", {taps, taps, taps, wt});
  return k.reshape({8 * wt.size(0), wt.size(1), 2, 2, 2});
}
}  // namespace

torch::Tensor SubPixelConvTranspose3dS2(const torch::Tensor& x, const torch::Tensor& weight, bool onednn) {
  const int64_t b = x.size(0), d = x.size(2), h = x.size(3), w = x.size(4), out = weight.size(1);
  const torch::Tensor xp = F::pad(x, F::PadFuncOptions({0, 1, 0, 1, 0, 1}));
  const torch::Tensor k = SubPixelKernel3d(weight);
  const torch::Tensor y = onednn ? at::mkldnn_convolution(xp.contiguous(), k.contiguous(), c10::nullopt, {0, 0, 0},
                                                          {1, 1, 1}, {1, 1, 1}, 1)
                                 : torch::conv3d(xp, k);
  // (b, pd, ph, pw, out, d, h, w) -> (b, out, d, pd, h, ph, w, pw)
  return y.view({b, 2, 2, 2, out, d, h, w}).permute({0, 4, 5, 1, 6, 2, 7, 3}).reshape({b, out, 2 * d, 2 * h, 2 * w});
}

torch::Tensor DepthFoldedConv3d(const torch::Tensor& x, const torch::Tensor& weight) {
  // out[o, z] = sum_k conv2d(x[:, :, z + k - 1], w[o, :, k]) is one 2-D convolution from the C*D
  // channels (c, z_in) to the O*D channels (o, z_out) whose kernel is zero unless
  // z_in = z_out + k - 1. table[z_out][z_in][k] marks those taps.
  const int64_t b = x.size(0), c = x.size(1), d = x.size(2), h = x.size(3), w = x.size(4), o = weight.size(0);
  torch::Tensor table = torch::zeros({d, d, 3}, torch::kFloat);  // explicit: training may set float64 as the default
  auto t = table.accessor<float, 3>();
  for (int64_t z = 0; z < d; ++z) {
    for (int64_t k = 0; k < 3; ++k) {
      if (z + k - 1 >= 0 && z + k - 1 < d) t[z][z + k - 1][k] = 1;
    }
  }
  const torch::Tensor w2 = torch::einsum("zik,ockhw->ozcihw", {table.to(weight.options()), weight})
                               .reshape({o * d, c * d, weight.size(3), weight.size(4)});
  const torch::Tensor y = torch::conv2d(x.reshape({b, c * d, h, w}), w2, {}, 1, weight.size(3) / 2);
  return y.view({b, o, d, h, w});
}

}  // namespace movedepth::net

namespace movedepth::net {
SyncBatchNormImpl::SyncBatchNormImpl(int64_t f, int dims, double e, double m)
    : features(f), spatial_dims(dims), eps(e), momentum(m) {
  weight = register_parameter("weight", torch::ones({f}));
  bias = register_parameter("bias", torch::zeros({f}));
  running_mean = register_buffer("running_mean", torch::zeros({f}));
  running_var = register_buffer("running_var", torch::ones({f}));
  num_batches_tracked = register_buffer("num_batches_tracked", torch::tensor(0, torch::dtype(torch::kLong)));
}

torch::Tensor SyncBatchNormImpl::forward(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == spatial_dims + 2, "SyncBatchNorm: expected a ", spatial_dims + 2, "-D input, got ", x.dim(), "-D");
  if (is_training() && SyncBatchNormGroup()) return SyncBatchNormForward(*this, x);
  if (is_training()) {
    torch::NoGradGuard no_grad;
    num_batches_tracked += 1;
  }
  return torch::batch_norm(x, weight, bias, running_mean, running_var, is_training(), momentum, eps,
                           at::globalContext().userEnabledCuDNN());
}
}  // namespace movedepth::net
