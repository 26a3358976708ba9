// Bodies of the `movedepth` subcommands, callable from tests. main.cc only parses arguments.
// Every command returns a Status whose message is the one line the CLI prints on failure.
#pragma once

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

struct ReconstructOptions {
  std::string input;        // drive folder, sequence folder, image folder or video file
  std::string calib;        // intrinsics YAML / KITTI calibration override
  std::string model;        // network checkpoint
  std::string expected_profile;  // non-empty: a model of another profile is an error
  std::string config_path;  // reconstruct YAML (configs/reconstruct.yaml)
  std::string out_dir;
  bool overwrite = false;
  std::optional<std::string> kind;  // overrides input.kind
  std::optional<int> camera;        // overrides input.camera
  std::optional<int> max_frames;    // overrides input.max_frames
  std::optional<int> threads;       // overrides threads
  bool progress = true;
};
Status RunReconstruct(const ReconstructOptions& options);

struct InfoOptions {
  std::string input;
  std::string calib;
  std::string kind = "auto";
  int camera = 2;
  bool decode = false;  // decode every frame (finds corrupt files)
};
Status RunInfo(const InfoOptions& options, std::ostream& out);

struct GroundTruthOptions {
  std::string input;  // KITTI raw drive (or odometry sequence: poses only)
  std::string calib;
  int camera = 2;
  std::string out_dir;
  std::string convention = "lidar_forward";  // lidar_forward | camera_z
  bool overwrite = false;
};
// Writes depth/<frame>.png (uint16, metres*256) for every frame with a velodyne scan,
// gt_trajectory_kitti.txt / gt_trajectory_tum.txt (world_from_cam, world = camera at frame 0)
// and groundtruth.json (conventions, counts).
Status RunGroundTruth(const GroundTruthOptions& options);

struct SynthOptions {
  std::string config_path;  // synth YAML; empty = defaults
  uint64_t seed = 1;
  int frames = 100;
  std::optional<int> width, height;  // override the config's camera size
  std::string out_dir;
  bool overwrite = false;
  bool progress = true;
};
// Renders a synthetic driving sequence in the KITTI raw layout (see viz/synthetic_world.h).
Status RunSynth(const SynthOptions& options);

struct TrainOptions {
  std::string config_path;  // train YAML (configs/train_*.yaml)
  std::string out_dir;      // overrides the config's out_dir
  bool resume = false;
  int max_steps = 0;        // > 0: stop after this many steps in this run (resume later)
  bool progress = true;
};
Status RunTrain(const TrainOptions& options);

struct EvalCommandOptions {
  std::string model, input, split, out;
  std::string gt = "auto", convention = "lidar_forward", crop = "auto";
  bool median_scaling = true;
  int stride = 1;
  int threads = 2;
  bool progress = true;
  std::string command_line;
};
// Evaluates depth (Eigen protocol) and writes the JSON report to `out`; prints the table.
Status RunEval(const EvalCommandOptions& options);

struct ExportModelOptions {
  std::string in, out;  // a training or inference checkpoint -> an inference checkpoint
  bool half = true;     // float16 weights (half the size)
};
// Writes the weights and profile of `in` as an inference checkpoint (no optimiser state).
Status RunExportModel(const ExportModelOptions& options);

struct ImportOfficialOptions {
  std::string dir;  // folder with the authors' eight .pth files
  std::string out;  // movedepth checkpoint to write
  bool half = false;
};
// Converts the authors' release into a movedepth checkpoint of the `official` profile.
Status RunImportOfficial(const ImportOfficialOptions& options);

}  // namespace movedepth
