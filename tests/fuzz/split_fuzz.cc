// Fuzz target: Eigen / KITTI split files ("folder frame side" a line).
#include "fuzz_util.h"
#include "movedepth/core/kitti.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::ReadSplitFile(movedepth::fuzz::WriteFile("split.txt", data, size));
  return 0;
}
