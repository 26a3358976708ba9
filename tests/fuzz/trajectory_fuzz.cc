// Fuzz target: trajectory files in KITTI (12 numbers a line) and TUM (t x y z qx qy qz qw) form.
#include "fuzz_util.h"
#include "movedepth/core/trajectory_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace movedepth;
  const std::string path = fuzz::WriteFile("trajectory.txt", data, size);
  (void)ReadKittiTrajectory(path);
  (void)ReadTumTrajectory(path);
  return 0;
}
