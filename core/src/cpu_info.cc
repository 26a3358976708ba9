#include "movedepth/core/cpu_info.h"

#include <fstream>

namespace movedepth {

CpuInfo DescribeCpu() {
  CpuInfo c;
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0 && line.find(':') != std::string::npos) {
      c.model = line.substr(line.find(':') + 1);
      c.model.erase(0, c.model.find_first_not_of(" \t"));
      break;
    }
  }
#if defined(__x86_64__) || defined(__i386__)
  c.avx2 = __builtin_cpu_supports("avx2") != 0;
  c.avx512f = __builtin_cpu_supports("avx512f") != 0;
  c.avx512_bf16 = __builtin_cpu_supports("avx512bf16") != 0;
#endif
  return c;
}

}  // namespace movedepth
