#include "movedepth/net/torch_runtime.h"

#include <torch/torch.h>

#include <atomic>
#include <thread>

namespace movedepth {

namespace {
std::atomic<int> g_threads{0};  // the process-wide count (0 = not configured yet)
thread_local int t_applied = 0;  // what this thread's OpenMP runtime was told
}  // namespace

void ConfigureTorchThreads(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  g_threads = threads;
  if (t_applied != threads) {
    torch::set_num_threads(threads);
    t_applied = threads;
  }
}

void UseConfiguredTorchThreads() {
  const int n = g_threads.load();
  if (n > 0 && t_applied != n) {
    torch::set_num_threads(n);
    t_applied = n;
  }
}

TorchRuntimeInfo GetTorchRuntimeInfo() {
  TorchRuntimeInfo info;
  info.version = std::to_string(TORCH_VERSION_MAJOR) + "." + std::to_string(TORCH_VERSION_MINOR) +
                 "." + std::to_string(TORCH_VERSION_PATCH);
  info.intra_op_threads = torch::get_num_threads();
  info.mkldnn = at::hasMKLDNN();
  info.cuda = torch::cuda::is_available();
  info.cuda_devices = info.cuda ? static_cast<int>(torch::cuda::device_count()) : 0;
  return info;
}

}  // namespace movedepth
