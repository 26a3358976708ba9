// Fuzz target: PCD point clouds.
#include "fuzz_util.h"
#include "movedepth/mapping/fusion.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::ReadPcd(movedepth::fuzz::WriteFile("map.pcd", data, size));
  return 0;
}
