// Fuzz target: the KITTI raw calibration folder (calib_cam_to_cam.txt, calib_velo_to_cam.txt,
// calib_imu_to_velo.txt, joined by kFileSeparator) and, on the whole input, a KITTI odometry
// calib.txt.
#include "fuzz_util.h"
#include "movedepth/core/kitti.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace movedepth;
  const auto parts = fuzz::SplitFiles(data, size, 3);
  const char* names[3] = {"raw/calib_cam_to_cam.txt", "raw/calib_velo_to_cam.txt", "raw/calib_imu_to_velo.txt"};
  for (size_t i = 0; i < 3; ++i) fuzz::WriteFile(names[i], i < parts.size() ? parts[i] : std::string_view());
  (void)ReadKittiRawCalibration(fuzz::ScratchDir() + "/raw");
  (void)ReadKittiOdometryCalibration(fuzz::WriteFile("calib.txt", data, size));
  return 0;
}
