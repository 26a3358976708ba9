// Fuzz target: one KITTI OXTS record (oxts/data/NNNNNNNNNN.txt) and the poses made from it.
#include "fuzz_util.h"
#include "movedepth/core/kitti.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace movedepth;
  Result<OxtsRecord> r = ReadOxtsRecord(fuzz::WriteFile("oxts.txt", data, size));
  if (r.ok()) (void)OxtsToImu0FromImu({*r, *r});
  return 0;
}
