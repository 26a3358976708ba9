// Made-up but well-formed KITTI files for the format tests (no real data).
#pragma once

#include <string>

#include "test_util.h"

namespace movedepth::testing {

// fx = fy = 700, cx = 600, cy = 180, size 1200x360; camera 2 has a 0.06 m baseline (tx = 42).
// velo -> cam0: the standard axis swap (x fwd, y left, z up -> x right, y down, z fwd) and
// T = (0, -0.08, -0.27); imu -> velo: identity rotation, T = (-0.8, 0.3, -0.8).
inline void WriteRawCalibration(const std::string& dir) {
  std::string cam = "calib_time: made up\ncorner_dist: 9.95e-02\n";
  for (int i = 0; i < 4; ++i) {
    const std::string n = "0" + std::to_string(i);
    const std::string tx = i == 2 ? "42" : i == 3 ? "-350" : "0";
    cam += "S_" + n + ": 1.392e+03 5.12e+02\n";
    cam += "R_rect_" + n + ": 1 0 0 0 1 0 0 0 1\n";
    cam += "S_rect_" + n + ": 1200 360\n";
    cam += "P_rect_" + n + ": 700 0 600 " + tx + " 0 700 180 0 0 0 1 0\n";
  }
  WriteText(dir + "/calib_cam_to_cam.txt", cam);
  WriteText(dir + "/calib_velo_to_cam.txt",
            "calib_time: made up\nR: 0 -1 0 0 0 -1 1 0 0\nT: 0 -0.08 -0.27\n"
            "delta_f: 0 0\ndelta_c: 0 0\n");
  WriteText(dir + "/calib_imu_to_velo.txt", "calib_time: made up\nR: 1 0 0 0 1 0 0 0 1\n"
            "T: -0.8 0.3 -0.8\n");
}

// 30 OXTS fields: lat lon alt roll pitch yaw vn ve vf ... (zeros elsewhere).
inline std::string OxtsLine(double lat, double lon, double yaw, double vf) {
  std::string s = std::to_string(lat) + " " + std::to_string(lon) + " 100 0 0 " +
                  std::to_string(yaw) + " 0 0 " + std::to_string(vf);
  for (int i = 9; i < 30; ++i) s += " 0";
  return s + "\n";
}

}  // namespace movedepth::testing
