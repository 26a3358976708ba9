#include "movedepth/core/torch_runtime.h"

#include <torch/torch.h>

#include <thread>

namespace movedepth {

void ConfigureTorchThreads(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  torch::set_num_threads(threads);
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
