// MOVEDepth inference throughput per frame pair (CPU, threads as given), at each profile's
// input size. The 3-D UNet runs through oneDNN (fast) or ATen's kernels (baseline).
#include <benchmark/benchmark.h>
#include <torch/csrc/autograd/profiler_legacy.h>

#include <cstdlib>

#include <opencv2/imgproc.hpp>

#include "losses.h"
#include "networks.h"
#include "movedepth/core/allocator.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/net/depth_estimator.h"
#include "movedepth/net/torch_runtime.h"
#include "training_internal.h"

namespace {

void BM_Estimate(benchmark::State& state, const char* profile, bool fast) {
  const int threads = static_cast<int>(state.range(0));
  movedepth::EstimatorOptions o;
  o.threads = threads;
  o.fast = fast;
  auto est = movedepth::DepthEstimator::Create(movedepth::BuiltinModelProfile(profile).value(), 1, o);
  if (!est.ok()) {
    state.SkipWithError(est.status().message().c_str());
    return;
  }
  const movedepth::ModelProfile& p = (*est)->profile();
  cv::Mat prev(p.height, p.width, CV_8UC3), cur(p.height, p.width, CV_8UC3);
  cv::randu(prev, 0, 255);
  cv::GaussianBlur(prev, prev, cv::Size(5, 5), 1.5);
  cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 2, 0, 1, 0);
  cv::warpAffine(prev, cur, shift, prev.size());
  const movedepth::Intrinsics k{0.58 * p.width, 1.92 * p.height, (p.width - 1) / 2.0, (p.height - 1) / 2.0, p.width, p.height};
  (void)(*est)->Estimate(&prev, cur, k);  // warm-up
  for (auto _ : state) {
    auto r = (*est)->Estimate(&prev, cur, k);
    benchmark::DoNotOptimize(r);
  }
  state.counters["frames_per_s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
  state.counters["params_M"] = (*est)->num_parameters() / 1e6;
}

BENCHMARK_CAPTURE(BM_Estimate, lite_fast, "lite", true)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Estimate, official_fast, "official", true)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Estimate, paper_fast, "paper", true)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Estimate, official_aten, "official", false)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// One adaptation / training step at batch 4 on the sample drive (its frames cached at the
// profile's size): batch assembly, the forward, the losses, the backward pass and Adam; bf16: the
// convolutions under bfloat16 autocast (MoveDepthModelImpl::set_bf16_autocast); mono1: the
// monocular loss at full resolution only (TrainConfig::mono_loss_scales 1).
void BM_TrainStep(benchmark::State& state, const char* profile, bool bf16, bool batch_only, int mono_scales) {
  namespace tr = movedepth::net::training;
  movedepth::ConfigureTorchThreads(static_cast<int>(state.range(0)));
  const movedepth::ModelProfile p = movedepth::BuiltinModelProfile(profile).value();
  movedepth::FrameSourceOptions so;
  so.path = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  auto src = movedepth::OpenFrameSource(so);
  if (!src.ok()) {
    state.SkipWithError(src.status().message().c_str());
    return;
  }
  std::vector<tr::Sequence> seqs;
  seqs.push_back(tr::DecodeSequence(**src, 0, (*src)->NumFrames(), p).value());
  std::vector<tr::SampleRef> samples;
  for (int i = 1; i + 1 < static_cast<int>(seqs[0].rgb.size()); ++i) samples.push_back({0, i});
  torch::manual_seed(1);
  movedepth::net::MoveDepthModel model(p);
  model->train();
  model->set_bf16_autocast(bf16);
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-4));
  movedepth::TrainConfig c;
  c.batch_size = 4;
  c.mono_loss_scales = mono_scales;
  int64_t step = 0;
  if (const char* trace = std::getenv("MOVEDEPTH_TRACE"); trace && !batch_only) {
    // A chrome://tracing file of 3 steps after 2 warm-up steps (per-op times of forward and backward).
    for (int i = 0; i < 2; ++i) {
      const tr::Batch b = tr::MakeBatch(seqs, samples, c, step, torch::kCPU, movedepth::ProfileIntrinsicsRule(p));
      tr::TrainingLosses(*model, b, c, step++).total.backward();
    }
    opt.zero_grad();
    torch::autograd::profiler::RecordProfile guard(std::string(trace) + "." + std::to_string(mono_scales) +
                                                   (bf16 ? ".bf16" : ".fp32"));
    for (int i = 0; i < 3; ++i) {
      const tr::Batch b = tr::MakeBatch(seqs, samples, c, step, torch::kCPU, movedepth::ProfileIntrinsicsRule(p));
      const tr::Losses L = tr::TrainingLosses(*model, b, c, step++);
      opt.zero_grad();
      L.total.backward();
      opt.step();
    }
  }
  for (auto _ : state) {
    const tr::Batch b = tr::MakeBatch(seqs, samples, c, step, torch::kCPU, movedepth::ProfileIntrinsicsRule(p));
    if (batch_only) {
      ++step;
      continue;
    }
    const tr::Losses L = tr::TrainingLosses(*model, b, c, step++);
    opt.zero_grad();
    L.total.backward();
    opt.step();
  }
  state.counters["steps_per_s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}

// The photometric error (SSIM + L1) forward and backward at batch 4, 320x96: the fused kernel
// against the ATen composition it replaces.
void BM_Photometric(benchmark::State& state, bool fused) {
  movedepth::ConfigureTorchThreads(static_cast<int>(state.range(0)));
  torch::manual_seed(1);
  const torch::Tensor target = torch::rand({4, 3, 96, 320});
  const torch::Tensor base = (target + 0.1 * torch::randn({4, 3, 96, 320})).clamp(0, 1);
  for (auto _ : state) {
    torch::Tensor pred = base.clone().requires_grad_(true);
    const torch::Tensor l = fused ? movedepth::net::PhotometricFused(pred, target, 0.85)
                                  : movedepth::net::PhotometricReference(pred, target, 0.85);
    l.sum().backward();
    benchmark::DoNotOptimize(pred.grad().data_ptr<float>());
  }
}

// The 3-D UNet's probability head (8 -> 1 channels, 3x3x3) at lite's cost volume (16 x 24 x 80):
// native conv3d (oneDNN) against the depth-folded 2-D convolution. Training: batch 4, forward and
// backward; inference: batch 1, forward (oneDNN called directly, as the fast path does).
void BM_ProbHead(benchmark::State& state, bool folded, bool train) {
  movedepth::ConfigureTorchThreads(static_cast<int>(state.range(0)));
  torch::manual_seed(1);
  const int64_t cin = state.range(1), cout = state.range(2), d = state.range(3), h = state.range(4), w = state.range(5);
  const torch::Tensor x0 = torch::randn({train ? 4 : 1, cin, d, h, w}), w0 = torch::randn({cout, cin, 3, 3, 3});
  for (auto _ : state) {
    if (train) {
      torch::Tensor x = x0.clone().requires_grad_(true), wt = w0.clone().requires_grad_(true);
      const torch::Tensor y = folded ? movedepth::net::DepthFoldedConv3d(x, wt) : torch::conv3d(x, wt, {}, 1, 1);
      y.sum().backward();
      benchmark::DoNotOptimize(x.grad().data_ptr<float>());
    } else {
      torch::NoGradGuard ng;
      const torch::Tensor y = folded ? movedepth::net::DepthFoldedConv3d(x0, w0) : movedepth::net::FastConv3d(x0, w0, 1, 1);
      benchmark::DoNotOptimize(y.data_ptr<float>());
    }
  }
}

// Args: threads, in, out channels, depth, height, width: the head (8 -> 1 at 16 x 24 x 80) and, for
// comparison, the UNet's first layer (8 -> 8) and a half-resolution layer (16 -> 16 at 8 x 12 x 40).
void ProbHeadShapes(benchmark::internal::Benchmark* b) {
  b->Args({2, 8, 1, 16, 24, 80})->Args({2, 8, 8, 16, 24, 80})->Args({2, 16, 16, 8, 12, 40});
}
BENCHMARK_CAPTURE(BM_ProbHead, train_conv3d, false, true)->Apply(ProbHeadShapes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_ProbHead, train_folded, true, true)->Apply(ProbHeadShapes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_ProbHead, infer_onednn, false, false)->Apply(ProbHeadShapes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_ProbHead, infer_folded, true, false)->Apply(ProbHeadShapes)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_CAPTURE(BM_TrainStep, lite, "lite", false, false, 4)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(10);
BENCHMARK_CAPTURE(BM_TrainStep, lite_mono1, "lite", false, false, 1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(10);
BENCHMARK_CAPTURE(BM_TrainStep, lite_bf16_mono1, "lite", true, false, 1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(10);
BENCHMARK_CAPTURE(BM_TrainStep, lite_bf16, "lite", true, false, 4)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(10);
// The batch assembly alone (sampling, flips, colour jitter, intrinsics), which training overlaps with the step.
BENCHMARK_CAPTURE(BM_TrainStep, lite_batch_only, "lite", false, true, 4)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Photometric, fused, true)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Photometric, aten, false)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

// The heap as the movedepth program sets it (core/allocator.h; MOVEDEPTH_MALLOC=off for glibc's
// defaults), so that these figures match what `adapt` and `reconstruct` see.
int main(int argc, char** argv) {
  const std::string mode = movedepth::ConfigureAllocator();
  benchmark::AddCustomContext("allocator", mode);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
