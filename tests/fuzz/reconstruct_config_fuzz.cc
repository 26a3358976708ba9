// Fuzz target: reconstruct.yaml (every section, adapt: included) as `reconstruct --config` reads it.
#include "fuzz_util.h"
#include "movedepth/apps/reconstruct_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::LoadReconstructConfig(movedepth::fuzz::WriteFile("reconstruct.yaml", data, size));
  return 0;
}
