// Fuzz target: the movedepth checkpoint loader (zip CRCs, profile, every weight's shape and
// finiteness), as `reconstruct --model`, `train --resume` and `adapt` use it after reading the file.
// Seed: run with MOVEDEPTH_FUZZ_WRITE_SEED=PATH to write a checkpoint of a tiny profile (a few
// hundred kB: libFuzzer truncates inputs over 1 MB unless -max_len says more) and exit;
// scripts/fuzz.sh does this and sets -max_len to the seed's size.
#include <torch/torch.h>

#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "checkpoint.h"
#include "fuzz_util.h"
#include "movedepth/core/model_profile.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* seed = std::getenv("MOVEDEPTH_FUZZ_WRITE_SEED");
  if (!seed) return 0;
  using namespace movedepth;
  Result<ModelProfile> p = ParseModelProfile(
      "base: lite\nname: tiny\nwidth: 128\nheight: 64\nencoder_width: 0.0625\ndecoder_width: 0.0625\n"
      "num_bins: 8\nnum_groups: 2\nfpn_base: 2\nreg3d_base: 2\n",
      "tiny fuzz profile");
  if (!p.ok()) {
    std::fprintf(stderr, "%s\n", p.status().message().c_str());
    std::exit(1);
  }
  torch::manual_seed(1);
  net::MoveDepthModel model(*p);
  Status s = net::SaveCheckpoint(seed, *model, /*half=*/true);
  if (!s.ok()) {
    std::fprintf(stderr, "%s\n", s.message().c_str());
    std::exit(1);
  }
  std::exit(0);
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // The bytes as LoadCheckpoint holds them after its one read of the file (writing each input to
  // a file and reading it back cost a third of the time of this 400 kB input).
  (void)movedepth::net::LoadCheckpointBytes(std::string_view(reinterpret_cast<const char*>(data), size),
                                            "model.ckpt");
  return 0;
}
