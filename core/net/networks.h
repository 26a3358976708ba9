// Internal (torch) building blocks of MOVEDepth. Module and parameter names reproduce the official
// state_dict keys (spec Appendix A), so the authors' .pth files map one to one.
#pragma once

#include <torch/torch.h>

#include <vector>

namespace movedepth::net {

// Batch norm (2-D or 3-D) whose training statistics span every rank while a sync group is set
// (distributed.h); otherwise exactly torch::nn::BatchNorm{2,3}d (eps, momentum, running
// statistics), with the same parameter and buffer names, so checkpoints and the authors' .pth
// files load unchanged.
struct SyncBatchNormImpl : torch::nn::Module {
  SyncBatchNormImpl(int64_t features, int spatial_dims, double eps = 1e-5, double momentum = 0.1);
  torch::Tensor forward(const torch::Tensor& x);
  int64_t features;
  int spatial_dims;
  double eps, momentum;
  torch::Tensor weight, bias, running_mean, running_var, num_batches_tracked;
};
TORCH_MODULE(SyncBatchNorm);

// ---- ResNet encoder (torchvision layout under "encoder."), Monodepth2 feature list.
struct ResNetBlockImpl : torch::nn::Module {
  ResNetBlockImpl(int in, int planes, int stride, bool bottleneck, int width_out);
  torch::Tensor forward(torch::Tensor x);
  bool bottleneck;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  SyncBatchNorm bn1{nullptr}, bn2{nullptr}, bn3{nullptr};
  torch::nn::Sequential downsample{nullptr};
};
TORCH_MODULE(ResNetBlock);

struct ResNetImpl : torch::nn::Module {
  // layers: 18 or 50; `num_input_images` frames stacked on channels; `width` scales all widths.
  ResNetImpl(int layers, int num_input_images, double width);
  torch::nn::Conv2d conv1{nullptr};
  SyncBatchNorm bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
  std::vector<int64_t> num_ch_enc;
};
TORCH_MODULE(ResNet);

struct ResnetEncoderImpl : torch::nn::Module {
  ResnetEncoderImpl(int layers, int num_input_images, double width);
  // x in [0, 1] RGB (B x 3*n x H x W); returns f0..f4 at H/2 .. H/32.
  std::vector<torch::Tensor> forward(torch::Tensor x);
  ResNet encoder{nullptr};
};
TORCH_MODULE(ResnetEncoder);

// sigmoid(z) where it is at most c, above that its tangent at sigmoid = c: c + c (1 - c) (z - z_c),
// z_c = log(c / (1 - c)). Continuous in value and slope; unbounded above. c in (0.5, 1).
torch::Tensor SigmoidWithLinearTail(const torch::Tensor& z, double c);

// ---- Monodepth2 depth decoder: sigmoid disparities at scales 0..3.
struct Conv3x3Impl : torch::nn::Module {  // reflection pad 1 + 3x3 conv (bias)
  Conv3x3Impl(int in, int out);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::ReflectionPad2d pad{nullptr};
  torch::nn::Conv2d conv{nullptr};
};
TORCH_MODULE(Conv3x3);

struct ConvBlockImpl : torch::nn::Module {  // Conv3x3 + ELU
  ConvBlockImpl(int in, int out);
  torch::Tensor forward(torch::Tensor x);
  Conv3x3 conv{nullptr};
};
TORCH_MODULE(ConvBlock);

struct DepthDecoderImpl : torch::nn::Module {
  DepthDecoderImpl(const std::vector<int64_t>& num_ch_enc, double width);
  // Returns sigmoid disparities sigma_0..sigma_3 (full .. 1/8 resolution); with linear_above = c
  // > 0 (ModelProfile::disparity_linear_above), SigmoidWithLinearTail(., c) instead.
  std::vector<torch::Tensor> forward(const std::vector<torch::Tensor>& features, double linear_above = 0.0);
  torch::nn::ModuleList decoder{nullptr};
  std::vector<int64_t> num_ch_dec;
};
TORCH_MODULE(DepthDecoder);

// ---- Pose decoder: axis-angle and translation (x 0.01), slot 0 used.
struct PoseDecoderImpl : torch::nn::Module {
  PoseDecoderImpl(int64_t enc_channels, double width);
  // Returns B x 6: axis-angle (3), translation (3) of slot 0.
  torch::Tensor forward(const torch::Tensor& f4);
  torch::nn::ModuleList net{nullptr};
};
TORCH_MODULE(PoseDecoder);

// ---- MVS feature pyramid (FPN4, base 8).
struct ConvBnReLUImpl : torch::nn::Module {
  ConvBnReLUImpl(int in, int out, int k, int stride);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::Conv2d conv{nullptr};
  SyncBatchNorm bn{nullptr};
};
TORCH_MODULE(ConvBnReLU);

struct Fpn4Impl : torch::nn::Module {
  explicit Fpn4Impl(int base);
  // x in [0, 1] RGB; returns {matching feature (4 base @ H/4), context (4 base @ H/4)}.
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& x);
  torch::nn::Sequential conv0{nullptr}, conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  torch::nn::Conv2d inner1{nullptr}, out{nullptr};
};
TORCH_MODULE(Fpn4);

// ---- 3-D UNet over the cost volume.
struct ConvBnReLU3dImpl : torch::nn::Module {
  ConvBnReLU3dImpl(int in, int out, int stride);
  torch::Tensor forward(torch::Tensor x, bool fast_batch1);
  torch::nn::Conv3d conv{nullptr};
  SyncBatchNorm bn{nullptr};
};
TORCH_MODULE(ConvBnReLU3d);

struct Reg3dImpl : torch::nn::Module {
  Reg3dImpl(int in, int base);
  // B x G x D x H x W -> logits B x D x H x W. `fast_batch1` routes batch-1 inference through
  // oneDNN instead of ATen's slow single-threaded 3-D kernels (same results up to rounding).
  torch::Tensor forward(const torch::Tensor& x, bool fast_batch1 = false);
  ConvBnReLU3d conv0{nullptr}, conv1{nullptr}, conv2{nullptr}, conv3{nullptr}, conv4{nullptr},
      conv5{nullptr}, conv6{nullptr};
  torch::nn::Sequential conv7{nullptr}, conv9{nullptr}, conv11{nullptr};
  torch::nn::Conv3d prob{nullptr};
};
TORCH_MODULE(Reg3d);

// ---- Convex upsampling x4 of depth with a mask from the context feature.
struct ConvexUpsampleImpl : torch::nn::Module {
  explicit ConvexUpsampleImpl(int feature_dim, int factor = 4);
  // depth B x H' x W', context B x C x H' x W' -> B x (4H') x (4W').
  torch::Tensor forward(const torch::Tensor& depth, const torch::Tensor& context);
  torch::nn::Sequential upsample_mask{nullptr};
  int factor;
};
TORCH_MODULE(ConvexUpsample);

// ---- Uncertainty from the entropy of P ("mask_cnn" in the official checkpoints).
struct UncertNetImpl : torch::nn::Module {
  UncertNetImpl();
  torch::Tensor forward(const torch::Tensor& entropy);
  torch::nn::Sequential conv1{nullptr}, conv2{nullptr};
  torch::nn::Conv2d head_convs{nullptr};
};
TORCH_MODULE(UncertNet);

// 3-D convolution through oneDNN at batch 1 (ATen's batch-1 CPU path is single-threaded). Equal
// to at::conv3d up to float rounding.
torch::Tensor FastConv3d(const torch::Tensor& x, const torch::Tensor& weight, int64_t stride,
                         int64_t padding);

// ConvTranspose3d(kernel 3, stride 2, padding 1, output_padding 1, no bias) as one stride-1 2x2x2
// convolution to 8x the output channels plus an interleave (weight: in x out x 3 x 3 x 3, the
// ConvTranspose3d layout). Differentiable in x and weight, so training uses it too; `onednn`
// calls oneDNN directly (batch-1 inference), else torch::conv3d (oneDNN at batch >= 2).
torch::Tensor SubPixelConvTranspose3dS2(const torch::Tensor& x, const torch::Tensor& weight, bool onednn);

// Conv3d (kernel 3, stride 1, padding 1, no bias) with few output channels, as one 2-D convolution
// over the depth-folded input (C*D -> O*D channels, a banded kernel). oneDNN's 3-D kernels are
// slow at O = 1 (the 3-D UNet's probability head); the folded form does ~D/3 x the arithmetic
// through its fast 2-D kernels. Differentiable in x and weight.
torch::Tensor DepthFoldedConv3d(const torch::Tensor& x, const torch::Tensor& weight);

}  // namespace movedepth::net
