#include "movedepth/core/allocator.h"

#include <cstdlib>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace movedepth {
namespace {
std::string& Mode() {
  static std::string mode = "not configured";
  return mode;
}
}  // namespace

const std::string& AllocatorMode() { return Mode(); }

std::string ConfigureAllocator() {
  const char* env = std::getenv("MOVEDEPTH_MALLOC");
  const std::string want = env && *env ? env : "retain";
#if defined(__GLIBC__)
  if (want == "off") {
    Mode() = "off";
  } else if (want == "retain") {
    const bool ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1 && mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1 &&
                    mallopt(M_TOP_PAD, 256 << 20) == 1;
    Mode() = ok ? "retain" : "unsupported";
  } else if (want == "top_pad") {
    Mode() = mallopt(M_TOP_PAD, 1 << 30) == 1 ? "top_pad" : "unsupported";
  } else {
    Mode() = "unknown MOVEDEPTH_MALLOC '" + want + "' (glibc defaults kept)";
  }
#else
  Mode() = "unsupported";
#endif
  return Mode();
}

}  // namespace movedepth
