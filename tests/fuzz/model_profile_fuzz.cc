// Fuzz target: model profile YAML (configs/model_*.yaml, and the profile stored in checkpoints).
#include <string>

#include "movedepth/core/model_profile.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::ParseModelProfile(std::string(reinterpret_cast<const char*>(data), size), "fuzz input");
  return 0;
}
