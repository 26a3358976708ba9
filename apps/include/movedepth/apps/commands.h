// Bodies of the `movedepth` subcommands, callable from tests. main.cc only parses arguments.
// Every command returns a Status whose message is the one line the CLI prints on failure.
#pragma once

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "movedepth/apps/reconstruct_config.h"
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
  // Command-line overrides of config keys (--camera -> input.camera, --set KEY=VALUE, ...),
  // applied after the YAML file, in order, with the YAML's ranges.
  std::vector<ConfigOverride> overrides;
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
  // KITTI raw: check the OXTS poses against the drive's own LiDAR. Consecutive velodyne scans are
  // registered (mapping/lidar_registration.h, from the OXTS relative pose); per pair the
  // direction of travel in the camera (lateral atan2(x, z), vertical atan2(-y, z), degrees) and
  // the heading change are compared with the OXTS poses'. The median lateral difference is a
  // constant yaw between the OXTS orientation and the sensors (an IMU-to-velodyne calibration or
  // INS heading bias): gt_trajectory_kitti_lidar_heading.txt is the OXTS trajectory with every
  // camera turned by it about its own y axis: pose' = R pose R^-1 with R = R_y(yaw), so the
  // cameras keep their places in the OXTS world and the world (camera 0) turns with them. The
  // vertical difference is reported, not corrected (it depends on the velodyne's elevation
  // calibration). Everything goes into groundtruth.json under "lidar_heading".
  bool lidar_heading = false;
  int lidar_max_pairs = 0;  // 0 = every pair of consecutive scans; else the first n (tests)
  int threads = 2;
};
// Writes depth/<frame>.png (uint16, metres*256) for every frame with a velodyne scan,
// gt_trajectory_kitti.txt / gt_trajectory_tum.txt (world_from_cam, world = camera at frame 0)
// and groundtruth.json (conventions, counts). Errors: lidar_heading on an input that is not a
// KITTI raw drive, or fewer than 3 registered pairs.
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
  // Data-parallel (every rank runs the same command with its own --rank); unset / empty = from the
  // environment (WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT), else 1 / 0 / 127.0.0.1:29500.
  std::optional<int> world_size, rank;
  std::optional<int> threads;  // overrides the config's `threads` (1..1024)
  std::string master, backend = "auto";
  double dist_timeout_s = 300;
};
Status RunTrain(const TrainOptions& options);

struct EvalCommandOptions {
  std::string model, input, split, out;
  std::string gt = "auto", convention = "lidar_forward", crop = "auto";
  bool median_scaling = true;
  bool known_speed = false;  // velocity guidance from the input's speed x dt
  bool truth_pose = false;   // the cost volume warps with the ground-truth pose (ablation)
  std::string cost_volume_poses;  // the cost volume warps with this trajectory's poses (KITTI format)
  bool wrong_source = false;  // the cost volume sees a frame from elsewhere (ablation)
  bool two_sided = false;     // cost volume from t - gap and t + gap (ablation)
  bool flip_average = false;  // test-time mirroring of every estimate
  double min_baseline_m = 0;  // source by travelled distance (0 = t - source_gap)
  int stride = 1;
  int source_gap = 1;  // the multi-view source of frame t is t - source_gap
  int threads = 2;
  bool progress = true;
  std::string command_line;
};
// Evaluates depth (Eigen protocol) and writes the JSON report to `out`; prints the table.
Status RunEval(const EvalCommandOptions& options);

struct BenchOptions {
  std::string profile;  // built-in name (lite | paper | official) or a profile YAML; "" = lite
  std::string model;    // or a checkpoint (its profile and weights)
  std::string input;    // optional: the first two frames of this input instead of a random texture
  std::string out;      // optional JSON report, written atomically
  int iterations = 20, warmup = 3;
  int threads = 0;      // 0 = all cores
  bool aten = false;    // ATen's 3-D convolution instead of oneDNN (the baseline)
  // A video instead of one pair: the two frames alternate (A,B then B,A ...), so each call's
  // previous frame is the last call's current one and its multi-view features are reused, as in
  // reconstruct's front end. Reported as frames per second.
  bool video = false;
  bool progress = true;
};
// Times Estimate on one frame pair (or a video, above): each stage's median / p90 and the
// end-to-end spread, pairs (frames) per second, minor page faults per pair and the peak RSS (a
// table on `out`).
Status RunBench(const BenchOptions& options, std::ostream& out);

struct ExportModelOptions {
  std::string in, out;  // a training or inference checkpoint -> an inference checkpoint
  bool half = true;     // float16 weights (half the size; BatchNorm statistics stay float32)
};
// Writes the weights and profile of `in` as an inference checkpoint (no optimiser state).
Status RunExportModel(const ExportModelOptions& options);

struct ImportOfficialOptions {
  std::string dir;  // folder with the authors' eight .pth files
  std::string out;  // movedepth checkpoint to write
  bool half = true;  // float16 weights (BatchNorm statistics stay float32), as export-model
};
// Converts the authors' release into a movedepth checkpoint of the `official` profile.
Status RunImportOfficial(const ImportOfficialOptions& options);

struct EvalTrajOptions {
  std::string est, gt;             // trajectory files (world_from_cam, metres)
  std::string format = "auto";     // auto (by the count of numbers per line) | kitti | tum
  std::string origin = "first";    // first: both expressed relative to their first matched pose | as_is
  bool correct_scale = false;      // RPE and segment errors after applying the Sim(3) scale
  double t_max_diff_s = 0.01;      // TUM association tolerance
  double t_offset_s = 0.0;         // added to the estimated timestamps before association
  int step_frames = 10;            // first-frame stride of the segment errors (devkit: 10)
  std::string out;                 // JSON report (optional)
  std::string plot;                // bird's-eye PNG (x-z plane, metres) of ground truth and estimate (optional)
  std::string compare;             // a second estimate drawn in the plot (e.g. before a change; optional)
  std::string command_line;
};
// ATE (no alignment, SE3, Sim3), RPE over 1 and 10 frames, KITTI segment errors (100..800 m) and
// the short-segment variant (10/20/50 m). Two TUM files are associated by timestamp; otherwise
// poses correspond by index (equal counts required). Prints a table to `out`.
Status RunEvalTraj(const EvalTrajOptions& options, std::ostream& out);

struct EvalDepthOptions {
  std::string dir;              // a `reconstruct` output folder (depth/*.png, summary.json)
  std::string input;            // the KITTI raw drive (or synthetic drive) it was made from
  bool median_scaling = false;  // default: score the metric depth as written
  double max_depth_m = 80;      // Eigen protocol cap
  int stride = 1;               // every n-th output frame
  std::string out;              // JSON report (optional)
};
// Scores the written depth PNGs in metres against the drive's GT (dense synthetic depth, else the
// velodyne Eigen-protocol depth with the Garg crop) on the frames that have it.
Status RunEvalDepth(const EvalDepthOptions& options, std::ostream& out);

struct EvalMapOptions {
  std::string dir;          // a `reconstruct` output folder (map.ply, trajectory, summary.json)
  std::string input;        // the KITTI raw drive it was made from (velodyne scans, OXTS poses) or a synthetic one
  double max_depth_m = 40;  // LiDAR points farther from the camera are not used (fusion's limit)
  double voxel_m = 0.05;    // the reference is thinned to one point per voxel
  // Optional: a KITTI-format trajectory (world_from_cam, one line per frame of the input drive,
  // e.g. `groundtruth --lidar-heading`'s) that replaces the input's own ground-truth poses, for
  // placing the scans and for the SE(3) alignment. Another number of poses than the drive has
  // frames is an error naming the file.
  std::string gt_poses;
  int threads = 2;
  std::string out;          // JSON report (optional)
};
// Scores the map against the drive's LiDAR scans (moved to the world by the OXTS poses, kept where
// the camera saw them): median/mean distance from map points to the LiDAR, precision and
// completeness within 0.2 m and 0.5 m; without alignment and after the trajectory's SE(3)
// alignment to the OXTS poses; each over all map points and over the LiDAR-covered ones (seen by a
// scan's camera within max_depth_m and inside the velodyne's vertical field of view from its
// position: the map points the LiDAR could have measured). Prints a table to `out`. A synthetic
// drive (viz/synthetic_world.h, with dense depth) is scored against its exact depth instead: every
// 5th reconstructed frame, every 4th pixel, moving cars left out, placed by the true poses; its
// "covered" points are those seen by one of those frames' cameras within max_depth_m.
Status RunEvalMap(const EvalMapOptions& options, std::ostream& out);

// `movedepth adapt`: the first half of `reconstruct --adapt` alone: fine-tunes `model` on the
// input's frames and writes `out` (an inference checkpoint) with <out stem>_log.csv,
// <out stem>_loss_curve.png and <out stem>_report.json beside it. A skipped adaptation (static
// video, too few frames, partial speed log) is an error naming the reason; nothing is written.
struct AdaptCommandOptions {
  std::string input, calib, model, out, config_path;
  std::vector<ConfigOverride> overrides;  // input.*, scale.speed_csv, adapt.*, threads
  bool overwrite = false;
  bool progress = true;
};
Status RunAdapt(const AdaptCommandOptions& options);

struct RenderOptions {
  std::string dir;                 // a `reconstruct` output folder
  std::string video = "map";       // map (the fused map along the trajectory) | depth (RGB | depth | U)
  std::string camera = "follow";   // map: follow | birdseye | orbit
  int width = 640, height = 360;   // map: frame size; depth: `height` is the panel height
  double point_size = 2.0;
  int max_points = 2000000;        // map: thin larger maps (every k-th point) for speed
  std::string color = "rgb";       // map: rgb | height | depth | uncertainty
  int first = 0, last = -1;        // frame range (inclusive; -1 = the last)
  std::string format = "mp4";      // mp4 | png (a folder of NNNNNN.png)
  std::string out;                 // default DIR/videos/<video>_<camera>_<color>.mp4 (or a folder)
  bool overwrite = false;
  bool progress = true;
};
// Re-renders the videos of an output folder with other settings. The depth video re-reads the
// input frames named in DIR/summary.json.
Status RunRender(const RenderOptions& options);

struct ExportOptions {
  std::string dir;                 // a `reconstruct` output folder
  std::string cloud;               // write the map here: .ply or .pcd (by extension)
  double voxel_m = 0;              // > 0: voxel-downsample the map first (metres)
  std::vector<double> crop;        // empty or 6 numbers: xmin ymin zmin xmax ymax zmax (world, metres)
  std::string trajectory;          // write the trajectory here
  std::string trajectory_format = "tum";  // kitti | tum
  bool overwrite = false;
};
// Point-cloud format conversion with voxel downsampling and a crop box; trajectory conversion.
Status RunExport(const ExportOptions& options, std::ostream& out);

}  // namespace movedepth
