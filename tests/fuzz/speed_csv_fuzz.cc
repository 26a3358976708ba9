// Fuzz target: the speed log (`--speed-csv`: timestamp_s,speed_mps lines, optional header) and
// interpolation in it.
#include "fuzz_util.h"
#include "movedepth/mapping/scale.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace movedepth;
  Result<SpeedLog> log = SpeedLog::Load(fuzz::WriteFile("speed.csv", data, size));
  if (log.ok()) {
    for (double t : {-1e300, 0.0, 0.5, 1.0, 1e9, 1e300}) (void)log->At(t);
  }
  return 0;
}
