// Synthetic world throughput: frames rendered and written per second, and bytes on disk per frame.
// Each iteration builds a world and generates kFrames frames into a temporary folder.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>

#include "movedepth/viz/synthetic_world.h"

namespace {

constexpr int kFrames = 20;

void BM_Synth(benchmark::State& state) {
  movedepth::SynthConfig c;
  c.width = static_cast<int>(state.range(0));
  c.height = static_cast<int>(state.range(1));
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("movedepth_bench_" + std::to_string(::getpid()))).string();
  double render = 0, write = 0, bytes = 0;
  int frames = 0;
  for (auto _ : state) {
    std::filesystem::remove_all(dir);
    auto res = movedepth::GenerateSyntheticSequence(c, 1, kFrames, dir);
    if (!res.ok()) {
      state.SkipWithError(res.status().message().c_str());
      break;
    }
    render += res->render_seconds;
    write += res->write_seconds;
    frames += kFrames;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
      if (e.is_regular_file()) bytes += static_cast<double>(e.file_size());
  }
  std::filesystem::remove_all(dir);
  state.counters["frames_per_s"] = benchmark::Counter(frames, benchmark::Counter::kIsRate);
  state.counters["render_ms_per_frame"] = frames ? 1e3 * render / frames : 0;
  state.counters["write_ms_per_frame"] = frames ? 1e3 * write / frames : 0;
  state.counters["bytes_per_frame"] = frames ? bytes / frames : 0;
}
BENCHMARK(BM_Synth)->Args({640, 192})->Args({1242, 375})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
