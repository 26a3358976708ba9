// Fuzz target: the `.pth` state-dict reader (zip container + the pickle subset), as used by
// `import-official`.
#include "fuzz_util.h"
#include "pth_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)movedepth::net::ReadStateDictPth(movedepth::fuzz::WriteFile("weights.pth", data, size));
  return 0;
}
