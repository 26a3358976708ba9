// Fuzz target: the intrinsics YAML given beside a video or image folder (`--intrinsics`).
#include "fuzz_util.h"
#include "movedepth/core/config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::LoadIntrinsicsYaml(movedepth::fuzz::WriteFile("intrinsics.yaml", data, size));
  return 0;
}
