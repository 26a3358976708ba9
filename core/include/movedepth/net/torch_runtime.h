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

// LibTorch starts with one thread on Debian's build: sets the process-wide intra-op thread count
// to `threads` (<= 0: the number of hardware threads) and applies it to the calling thread. A
// repeated call with the same count does nothing.
void ConfigureTorchThreads(int threads);
// In a thread the program started itself (e.g. a prefetch thread): applies the process-wide
// count to this thread's OpenMP runtime, once (an OpenMP thread count is per thread).
void UseConfiguredTorchThreads();

TorchRuntimeInfo GetTorchRuntimeInfo();

}  // namespace movedepth
