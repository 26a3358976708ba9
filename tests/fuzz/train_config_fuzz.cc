// Fuzz target: the training config (`train --config`).
#include "fuzz_util.h"
#include "movedepth/net/training.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::LoadTrainConfig(movedepth::fuzz::WriteFile("train.yaml", data, size));
  return 0;
}
