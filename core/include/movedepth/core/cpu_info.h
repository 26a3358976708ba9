// The CPU a run's timings come from. oneDNN picks its kernels by the vector extensions present,
// so step and inference times (and, in the last digits, trained weights) differ between CPUs:
// measured on 2-core hosts, `bench --profile paper` 316-355 ms a pair without AVX-512 and
// 182-184 ms with AVX-512 and AVX512-BF16 (README, session 18).
#pragma once

#include <string>

namespace movedepth {

struct CpuInfo {
  std::string model = "unknown";  // /proc/cpuinfo's first "model name"; "unknown" where there is none
  bool avx2 = false, avx512f = false, avx512_bf16 = false;  // as this process's CPU reports them
};

// Reads /proc/cpuinfo once per call (no errors: missing fields stay at their defaults).
CpuInfo DescribeCpu();

}  // namespace movedepth
