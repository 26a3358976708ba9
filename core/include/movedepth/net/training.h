// Self-supervised MOVEDepth training (spec §3-4) behind a torch-free interface.
//
// Data: KITTI-raw-layout drives (real, or made by `movedepth synth`) or any other frame source;
// frames are decoded once, resized to the profile's input size and cached in memory. A sample is
// the triplet (t-1, t, t+1) of one sequence.
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/config.h"
#include "movedepth/core/model_profile.h"
#include "movedepth/core/status.h"

namespace movedepth {

struct TrainConfig {
  std::string profile = "lite";   // builtin name or a profile YAML path
  // Optional: a checkpoint whose weights start a fresh run (fine-tuning). Every parameter and
  // buffer is copied by name; the profiles may differ where no tensor shape changes (num_bins,
  // velocity rule, beta), and a missing or differently shaped tensor is an error naming it.
  // Ignored on --resume (the training checkpoint has the weights).
  std::string init_weights;
  std::vector<std::string> sequences;  // drive / sequence folders (any frame source kind)
  std::string split_file;          // optional Eigen-style split ("folder frame side") over `split_root`
  std::string split_root;
  int camera = 2;
  // Optimisation.
  int batch_size = 4;
  int steps = 6000;
  double learning_rate = 2e-4;
  int lr_step = 4500;     // StepLR: multiply by lr_gamma every lr_step steps
  double lr_gamma = 0.1;
  uint64_t seed = 1;
  int threads = 2;
  std::string device = "cpu";
  // Loading: sequences are decoded into the frame cache by `loader_threads` threads, and with
  // `prefetch` the next batch is assembled (augmented) on a background thread while the current
  // step runs. A batch depends only on (seed, step), so neither changes the result.
  int loader_threads = 2;
  bool prefetch = true;
  // Augmentation.
  double color_jitter_prob = 0.5;  // brightness/contrast/saturation in [0.8, 1.2], hue +-0.1
  bool shared_color_jitter = true;  // one draw per sample (Monodepth2); false = per frame (the authors' code)
  double flip_prob = 0.5;
  // Losses (defaults follow the authors' code, spec §3; each switch is a named deviation).
  double ssim_weight = 0.85;
  double smoothness_weight = 1e-3;
  bool mask_loss = false;        // the undocumented masked-reference consistency loss (x100)
  bool fuse_ssim = false;        // paper: SSIM in L_fuse too (code: L1 only)
  int velocity_warmup_steps = 0;  // fixed range (s = depth_bin_fac) before this step (the authors' epochs 0-8)
  // Velocity supervision (PackNet-SfM; not in the paper): weight of | velocity_ratio x |t| - v dt |
  // (metres) on frame pairs whose speed is known (KITTI OXTS, a speed log). 0 = off (the spec).
  // With it on, known speeds also set the cost volume's velocity, as inference does.
  double velocity_weight = 0.0;
  // Checkpoints and logs.
  std::string out_dir = "runs/train";
  int checkpoint_every = 200;
  int log_every = 10;
};

Result<TrainConfig> LoadTrainConfig(const std::string& path);
std::string TrainConfigToYaml(const TrainConfig& config);

struct TrainSummary {
  int steps_done = 0;
  double seconds = 0.0;
  double last_loss = 0.0;
  std::string checkpoint;  // the last checkpoint written
};

// Trains from scratch, or from <out_dir>/last.ckpt when `resume`. Writes last.ckpt every
// checkpoint_every steps (atomically), train_log.csv and loss_curve.png. A non-finite loss stops
// the run with an error and keeps the last good checkpoint. `max_steps_this_run` > 0 stops early
// (for session-limited runs; resume later). Progress goes to stderr.
Result<TrainSummary> RunTraining(const TrainConfig& config, bool resume, int max_steps_this_run = 0,
                                 bool progress = true);

}  // namespace movedepth
