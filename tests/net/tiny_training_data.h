// The tiny profile and two short synthetic drives that the training tests train on.
#pragma once

#include <string>
#include <vector>

#include "movedepth/viz/synthetic_world.h"
#include "test_util.h"

namespace movedepth::testing {

// Writes <dir>/tiny.yaml and two 6-frame 128x64 drives (seeds 101, 102); returns the drive folders.
inline std::vector<std::string> WriteTinyTrainingData(const TempDir& dir) {
  WriteText(dir / "tiny.yaml",
            "base: lite\nname: tiny\nwidth: 128\nheight: 64\nencoder_width: 0.125\ndecoder_width: 0.25\n"
            "num_bins: 8\nnum_groups: 4\nfpn_base: 4\nreg3d_base: 4\n");
  SynthConfig s;
  s.width = 128;
  s.height = 64;
  s.speed_profile = {{8.0, 0.0, 5.0}};
  std::vector<std::string> drives;
  for (int seed : {101, 102}) {
    auto r = GenerateSyntheticSequence(s, seed, 6, dir / ("seq" + std::to_string(seed)));
    EXPECT_TRUE(r.ok()) << r.status().message();
    if (r.ok()) drives.push_back(r->drive_dir);
  }
  return drives;
}

}  // namespace movedepth::testing
