// One point of a fused map: what mapping/ writes (fusion, PLY/PCD) and viz/ renders.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace movedepth {

struct MapPoint {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();  // world frame, metres
  uint8_t r = 0, g = 0, b = 0;                          // colour, 8-bit RGB
  float confidence = 0;                                 // summed fusion weight of the voxel
};

}  // namespace movedepth
