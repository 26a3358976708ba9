// MOVEDepth inference throughput per frame pair (CPU, threads as given), at each profile's
// input size. The 3-D UNet runs through oneDNN (fast) or ATen's kernels (baseline).
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include "movedepth/net/depth_estimator.h"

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

}  // namespace

BENCHMARK_MAIN();
