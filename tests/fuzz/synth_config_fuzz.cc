// Fuzz target: the synthetic world's config (`synth --config`).
#include "fuzz_util.h"
#include "movedepth/viz/synthetic_world.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::LoadSynthConfig(movedepth::fuzz::WriteFile("synth.yaml", data, size));
  return 0;
}
