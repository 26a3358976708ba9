// LibTorch runtime set-up, without exposing torch types. Part of movedepth_net (the only target
// that links LibTorch); available when built with MOVEDEPTH_WITH_TORCH.
#pragma once

#include <string>

namespace movedepth {

struct TorchRuntimeInfo {
  std::string version;       // e.g. "1.13.1"
  int intra_op_threads = 0;  // threads torch uses now
  bool mkldnn = false;       // oneDNN available (fast conv2d/conv3d paths)
  bool cuda = false;         // a CUDA device is usable
  int cuda_devices = 0;
};

// LibTorch starts with one thread on Debian's build: set intra-op threads to `threads`
// (<= 0: the number of hardware threads). Call once before any network work.
void ConfigureTorchThreads(int threads);

TorchRuntimeInfo GetTorchRuntimeInfo();

}  // namespace movedepth
