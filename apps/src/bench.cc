// movedepth bench: the network's time per frame pair, stage by stage and end to end.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "movedepth/apps/commands.h"
#include "movedepth/core/allocator.h"
#include "movedepth/core/console.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/thread_wait.h"
#include "summary_schema.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include "movedepth/net/depth_estimator.h"
#include "movedepth/net/torch_runtime.h"
#endif

namespace movedepth {
namespace {

struct Spread {
  double median = 0, mean = 0, p10 = 0, p90 = 0, min = 0, max = 0;
};

Spread SpreadOf(std::vector<double> v) {
  Spread s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) { return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))]; };
  s.median = at(0.5);
  s.p10 = at(0.1);
  s.p90 = at(0.9);
  s.min = v.front();
  s.max = v.back();
  for (double x : v) s.mean += x / v.size();
  return s;
}

long MinorFaults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

long PeakRssKib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

}  // namespace

Status RunBench(const BenchOptions& o, std::ostream& out) {
#ifdef MOVEDEPTH_HAVE_TORCH
  if (o.iterations < 1 || o.iterations > 100000) return InvalidArgument("--iterations must be in [1, 100000]");
  if (o.warmup < 0 || o.warmup > 1000) return InvalidArgument("--warmup must be in [0, 1000]");
  if (o.threads < 0 || o.threads > 1024) return InvalidArgument("--threads must be in [0, 1024] (0 = all cores)");
  if (!o.model.empty() && !o.profile.empty()) return InvalidArgument("give --model or --profile, not both");
  EstimatorOptions eo;
  eo.threads = o.threads;
  eo.fast = !o.aten;
  eo.time_stages = true;
  std::unique_ptr<DepthEstimator> est;
  if (!o.model.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(est, DepthEstimator::Load(o.model, eo));
  } else {
    const std::string name = o.profile.empty() ? "lite" : o.profile;
    Result<ModelProfile> p = name.find(".yaml") != std::string::npos || name.find('/') != std::string::npos
                                 ? LoadModelProfile(name)
                                 : BuiltinModelProfile(name);
    if (!p.ok()) return p.status().WithContext("--profile");
    MOVEDEPTH_ASSIGN_OR_RETURN(est, DepthEstimator::Create(*p, 1, eo));
  }
  const ModelProfile& p = est->profile();
  // Frames: two consecutive frames of --input, or a blurred random texture and its 2-px shift.
  cv::Mat prev, cur;
  Intrinsics k;
  if (!o.input.empty()) {
    FrameSourceOptions so;
    so.path = o.input;
    MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> src, OpenFrameSource(so));
    if (src->NumFrames() < 2) return InvalidArgument(o.input + ": needs at least two frames");
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame a, src->Read(0));
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame b, src->Read(1));
    prev = a.image;
    cur = b.image;
    k = src->intrinsics();
  } else {
    prev.create(p.height, p.width, CV_8UC3);
    cv::randu(prev, 0, 255);
    cv::GaussianBlur(prev, prev, cv::Size(5, 5), 1.5);
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 2, 0, 1, 0);
    cv::warpAffine(prev, cur, shift, prev.size());
    k = {0.58 * p.width, 1.92 * p.height, (p.width - 1) / 2.0, (p.height - 1) / 2.0, p.width, p.height};
  }
  const CpuInfo cpu = DescribeCpu();  // the host the figures come from: timings of different CPUs do not compare
  if (o.progress) {
    std::fprintf(Console(), "[bench] profile %s (%lld parameters), network input %dx%d, frames %dx%d, %d threads, "
                 "allocator %s, %s; %d warm-up + %d timed pairs\n[bench] CPU %s (AVX2 %s, AVX-512 %s, AVX512-BF16 %s)\n",
                 p.name.c_str(), static_cast<long long>(est->num_parameters()), p.width, p.height, cur.cols, cur.rows,
                 GetTorchRuntimeInfo().intra_op_threads, AllocatorMode().c_str(), OpenMpWaitSetting().c_str(), o.warmup,
                 o.iterations, cpu.model.c_str(), cpu.avx2 ? "yes" : "no", cpu.avx512f ? "yes" : "no",
                 cpu.avx512_bf16 ? "yes" : "no");
    std::fflush(Console());
  }
  // One pair: (prev, cur) every call. A video: the frames alternate roles, so each call's source
  // is the last call's current frame.
  auto run = [&](int i) {
    const bool swap = o.video && (i % 2 == 1);
    return est->Estimate(swap ? &cur : &prev, swap ? prev : cur, k).status();
  };
  for (int i = 0; i < o.warmup; ++i) MOVEDEPTH_RETURN_IF_ERROR(run(i));
  const int64_t reused0 = est->reused_source_features();
  std::vector<double> total;
  std::map<std::string, std::vector<double>> stages;
  std::vector<std::string> order;
  const long faults0 = MinorFaults();
  for (int i = 0; i < o.iterations; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    MOVEDEPTH_RETURN_IF_ERROR(run(o.warmup + i));
    total.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    for (const StageTime& s : est->last_stage_times()) {
      if (!stages.count(s.stage)) order.push_back(s.stage);
      stages[s.stage].push_back(s.ms);
    }
  }
  const double faults = static_cast<double>(MinorFaults() - faults0) / o.iterations;
  const Spread t = SpreadOf(total);
  nlohmann::json j = {{"profile", p.name},
                      {"parameters", est->num_parameters()},
                      {"network_input", {p.width, p.height}},
                      {"frame_size", {cur.cols, cur.rows}},
                      {"threads", GetTorchRuntimeInfo().intra_op_threads},
                      {"oneDNN_unet3d", !o.aten},
                      {"allocator", AllocatorMode()},
                      {"openmp_wait", OpenMpWaitSetting()},
                      {"cpu", CpuToJson(cpu)},
                      {"warmup", o.warmup},
                      {"iterations", o.iterations},
                      {"video", o.video},
                      {"source_features_reused", est->reused_source_features() - reused0},
                      {"minor_page_faults_per_pair", faults},
                      {"peak_rss_mib", PeakRssKib() / 1024.0}};
  char line[512];
  out << "stage                 median ms   p90 ms\n";
  for (const std::string& name : order) {
    const Spread s = SpreadOf(stages[name]);
    std::snprintf(line, sizeof(line), "%-20s %10.2f %8.2f\n", name.c_str(), s.median, s.p90);
    out << line;
    j["stages_ms"][name] = {{"median", s.median}, {"p90", s.p90}, {"mean", s.mean}};
  }
  std::snprintf(line, sizeof(line),
                "end to end: median %.1f ms (mean %.1f, p10 %.1f, p90 %.1f, min %.1f, max %.1f) = %.2f %s/s; "
                "%.0f minor page faults per pair, peak RSS %.0f MiB\n",
                t.median, t.mean, t.p10, t.p90, t.min, t.max, 1000.0 / t.median, o.video ? "frames" : "pairs", faults,
                PeakRssKib() / 1024.0);
  out << line;
  j["end_to_end_ms"] = {{"median", t.median}, {"mean", t.mean}, {"p10", t.p10}, {"p90", t.p90}, {"min", t.min}, {"max", t.max}};
  j[o.video ? "frames_per_s" : "pairs_per_s"] = 1000.0 / t.median;
  if (!o.out.empty()) MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out, j.dump(1) + "\n"));
  return Status::Ok();
#else
  (void)o;
  (void)out;
  return Unimplemented("this build has no LibTorch (MOVEDEPTH_WITH_TORCH=OFF)");
#endif
}

}  // namespace movedepth
