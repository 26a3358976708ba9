// Fuzz target: PLY point clouds (`export`, `render`, `eval-map` read them).
#include "fuzz_util.h"
#include "movedepth/mapping/fusion.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::ReadPly(movedepth::fuzz::WriteFile("map.ply", data, size));
  return 0;
}
