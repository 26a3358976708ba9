// movedepth: monocular driving video -> depth, metric trajectory, fused map, videos.
// Argument parsing only; the command bodies live in movedepth_commands.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "movedepth/apps/commands.h"
#include "movedepth/core/allocator.h"
#include "movedepth/core/console.h"
#include "movedepth/core/thread_wait.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include "movedepth/net/torch_runtime.h"
#endif

namespace {

// Our message first; what libraries printed (libpng, FFmpeg, ...) after it, behind a header.
int Report(const movedepth::Status& s) {
  if (!s.ok()) std::fprintf(movedepth::Console(), "movedepth: error: %s\n", s.message().c_str());
  movedepth::FlushLibraryOutput();
  return s.ok() ? 0 : 1;
}

}  // namespace

namespace {

// A flag that overrides one key of the reconstruct YAML, checked with the YAML's ranges.
void AddOverrideFlag(CLI::App* app, std::vector<movedepth::ConfigOverride>& overrides, const char* flag,
                     const char* key, const char* help) {
  app->add_option_function<std::string>(
      flag, [&overrides, flag, key](const std::string& v) { overrides.push_back({key, v, flag}); },
      std::string(help) + " (= " + key + ")");
}

// --set KEY=VALUE (repeatable): any key of the reconstruct YAML.
void AddSetOption(CLI::App* app, std::vector<movedepth::ConfigOverride>& overrides) {
  app->add_option_function<std::vector<std::string>>(
         "--set",
         [&overrides](const std::vector<std::string>& kvs) {
           for (const std::string& kv : kvs) {
             const size_t eq = kv.find('=');
             overrides.push_back({kv.substr(0, eq), eq == std::string::npos ? "" : kv.substr(eq + 1), "--set " + kv});
           }
         },
         "Override any reconstruct YAML key: --set scale.camera_height_m=1.7 (repeatable)")
      ->take_all();
}

// The input and thread flags shared by reconstruct and adapt.
void AddInputFlags(CLI::App* app, std::vector<movedepth::ConfigOverride>& overrides) {
  AddOverrideFlag(app, overrides, "--kind", "input.kind", "Input kind: auto|kitti_raw|kitti_odometry|image_folder|video");
  AddOverrideFlag(app, overrides, "--camera", "input.camera", "KITTI camera index (raw 2|3, odometry 0..3)");
  AddOverrideFlag(app, overrides, "--max-frames", "input.max_frames", "Use at most this many frames (0 = all)");
  AddOverrideFlag(app, overrides, "--threads", "threads", "CPU threads");
}

CLI::App* AddAdapt(CLI::App& app, movedepth::AdaptCommandOptions& ad) {
  CLI::App* a = app.add_subcommand("adapt", "Fine-tune a model on one input's own frames (self-supervised)");
  a->add_option("--input", ad.input, "KITTI raw drive, KITTI odometry sequence, image folder or video")->required();
  a->add_option("--calib", ad.calib, "Intrinsics YAML (folders, videos) or KITTI calibration override");
  a->add_option("--model", ad.model, "Base checkpoint (read only)")->required();
  a->add_option("--out", ad.out, "Adapted checkpoint to write (its log, loss curve and report beside it)")->required();
  a->add_option("--config", ad.config_path, "Reconstruction YAML: its input, scale and adapt sections apply");
  AddOverrideFlag(a, ad.overrides, "--steps", "adapt.steps", "Optimiser steps (default 400)");
  AddOverrideFlag(a, ad.overrides, "--minutes", "adapt.max_minutes", "Time budget in minutes (0 = none)");
  AddOverrideFlag(a, ad.overrides, "--seed", "adapt.seed", "Data order and augmentation seed");
  AddInputFlags(a, ad.overrides);
  AddOverrideFlag(a, ad.overrides, "--speed-csv", "scale.speed_csv", "Speed log 'timestamp_s,speed_mps' (velocity supervision)");
  AddSetOption(a, ad.overrides);
  a->add_flag("--overwrite", ad.overwrite, "Replace an existing output checkpoint");
  a->add_flag("!--no-progress", ad.progress, "Do not print progress");
  return a;
}

// `reconstruct`: each config flag becomes an override of its YAML key (checked with its ranges).
CLI::App* AddReconstruct(CLI::App& app, movedepth::ReconstructOptions& rec) {
  CLI::App* r = app.add_subcommand("reconstruct", "Reconstruct a drive: depth, trajectory, map, videos");
  r->add_option("--input", rec.input, "KITTI raw drive, KITTI odometry sequence, image folder or video")
      ->required();
  r->add_option("--calib", rec.calib, "Intrinsics YAML (folders, videos) or KITTI calibration override");
  r->add_option("--model", rec.model, "Network checkpoint (e.g. data_samples/model_lite.ckpt)");
  r->add_option("--profile", rec.expected_profile, "Require a model of this profile (official|paper|lite)");
  r->add_option("--config", rec.config_path, "Reconstruction YAML (see configs/reconstruct.yaml)");
  r->add_option("--out", rec.out_dir, "Output folder")->required();
  r->add_flag("--overwrite", rec.overwrite, "Allow writing into a non-empty output folder");
  AddInputFlags(r, rec.overrides);
  AddOverrideFlag(r, rec.overrides, "--speed-csv", "scale.speed_csv", "Speed log 'timestamp_s,speed_mps' for the metric scale");
  r->add_flag_function(
      "--adapt", [&rec](int64_t) { rec.overrides.push_back({"adapt.enabled", "true", "--adapt"}); },
      "Fine-tune the model on this input's frames first (= adapt.enabled; see the adapt: section)");
  AddSetOption(r, rec.overrides);
  r->add_flag("!--no-progress", rec.progress, "Do not print progress");
  return r;
}

CLI::App* AddEvalTraj(CLI::App& app, movedepth::EvalTrajOptions& et) {
  CLI::App* etc = app.add_subcommand("eval-traj", "Trajectory metrics: ATE, RPE, KITTI segment errors");
  etc->add_option("--est", et.est, "Estimated trajectory (KITTI or TUM file)")->required();
  etc->add_option("--gt", et.gt, "Ground-truth trajectory (KITTI or TUM file)")->required();
  etc->add_option("--format", et.format, "auto | kitti | tum (default auto: 12 or 8 numbers per line)");
  etc->add_option("--origin", et.origin, "first (both relative to their first pose, default) | as_is");
  etc->add_flag("--correct-scale", et.correct_scale, "RPE and segment errors after the Sim(3) scale");
  etc->add_option("--t-max-diff", et.t_max_diff_s, "TUM association tolerance, seconds (default 0.01)");
  etc->add_option("--t-offset", et.t_offset_s, "Seconds added to the estimated timestamps (default 0)");
  etc->add_option("--step", et.step_frames, "First-frame stride of the segment errors (default 10)");
  etc->add_option("--out", et.out, "JSON report to write");
  etc->add_option("--plot", et.plot, "Bird's-eye plot (PNG) of ground truth and estimate, no alignment");
  etc->add_option("--compare", et.compare, "Another estimate (same format) to draw in the plot");
  return etc;
}

CLI::App* AddEvalDepth(CLI::App& app, movedepth::EvalDepthOptions& ed) {
  CLI::App* c = app.add_subcommand("eval-depth", "Score a reconstruct folder's metric depth PNGs against the drive's GT");
  c->add_option("dir", ed.dir, "Output folder of movedepth reconstruct")->required();
  c->add_option("--input", ed.input, "The KITTI raw (or synthetic) drive it was made from")->required();
  c->add_flag("--median-scaling", ed.median_scaling, "Scale each frame by median(GT) / median(prediction) first");
  c->add_option("--max-depth", ed.max_depth_m, "Depth cap, metres (default 80)");
  c->add_option("--stride", ed.stride, "Every n-th output frame (default 1)");
  c->add_option("--out", ed.out, "JSON report to write");
  return c;
}

CLI::App* AddEval(CLI::App& app, movedepth::EvalCommandOptions& ev) {
  CLI::App* e = app.add_subcommand("eval", "Evaluate depth (Eigen protocol): mono, MVS fixed range, MVS, fused");
  e->add_option("--model", ev.model, "movedepth checkpoint")->required();
  e->add_option("--input", ev.input, "KITTI raw drive (real or synthetic)")->required();
  e->add_option("--split", ev.split, "Eigen split file: evaluate its frames of this drive");
  e->add_option("--gt", ev.gt, "auto | dense | velodyne");
  e->add_option("--convention", ev.convention, "velodyne GT depth: lidar_forward (published) | camera_z");
  e->add_option("--crop", ev.crop, "auto | garg | none");
  e->add_flag("!--no-median-scaling", ev.median_scaling, "Report without per-image median scaling");
  e->add_option("--stride", ev.stride, "Evaluate every n-th frame (dense GT)");
  e->add_option("--source-gap", ev.source_gap,
                "Multi-view source frame t-N instead of t-1 (reports PoseNet's translation per frame)");
  e->add_flag("--known-speed", ev.known_speed,
              "Velocity guidance from the input's speed x dt (OXTS, synthetic), as reconstruct uses it, "
              "instead of PoseNet's translation x the profile's velocity_ratio");
  e->add_option("--poses", ev.cost_volume_poses,
                 "The cost volume warps with this trajectory's poses (KITTI format, world_from_cam, one line per "
                 "frame: e.g. reconstruct's trajectory_kitti.txt), translation / velocity_ratio, the range from its "
                 "metres; for models adapted with adapt.geometric_source_pose");
  e->add_flag("--truth-pose", ev.truth_pose,
              "Ablation: the cost volume warps with the drive's ground-truth pose (OXTS, synthetic; translation "
              "/ velocity_ratio) and the velocity guidance takes its metres; PoseNet's figures stay PoseNet's");
  e->add_option("--min-baseline", ev.min_baseline_m,
                "Source by travelled distance: the nearest earlier frame at least this many metres back (known speed), "
                "at most --source-gap frames back")
      ->check(CLI::Range(0.0, 1000.0));
  e->add_flag("--two-sided", ev.two_sided,
              "Ablation: a two-sided cost volume, frames t - gap and t + gap (mean of the correlations)");
  e->add_flag("--flip-average", ev.flip_average,
              "Test-time mirroring: the network also runs on the mirrored frames, and the depths are blended in "
              "inverse depth (Monodepth2's post-processing; about twice the network time)");
  e->add_flag("--wrong-source", ev.wrong_source,
              "Ablation: the cost volume's source image is a frame from elsewhere in the drive (t + N/2), warped "
              "with the true pair's ground-truth pose; PoseNet and the range see the true pair");
  e->add_option("--threads", ev.threads, "CPU threads");
  e->add_option("--out", ev.out, "JSON report to write");
  e->add_flag("!--no-progress", ev.progress, "Do not print progress");
  return e;
}

}  // namespace

int Main(int argc, char** argv) {
  CLI::App app{"movedepth: MOVEDepth monocular depth, metric trajectory, fused map and videos"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "movedepth 0.1.0");

  movedepth::ReconstructOptions rec;
  CLI::App* r = AddReconstruct(app, rec);

  movedepth::AdaptCommandOptions adapt;
  CLI::App* ad = AddAdapt(app, adapt);

  movedepth::InfoOptions info;
  CLI::App* i = app.add_subcommand("info", "Describe an input as the loaders see it");
  i->add_option("--input", info.input, "Input path")->required();
  i->add_option("--calib", info.calib, "Intrinsics YAML or KITTI calibration override");
  i->add_option("--kind", info.kind, "Input kind (default auto)");
  i->add_option("--camera", info.camera, "KITTI camera index (default 2)");
  i->add_flag("--decode", info.decode, "Decode every frame to find corrupt ones");
  bool build_info = false;
  i->add_flag("--build", build_info, "Also print the LibTorch runtime of this build");

  movedepth::GroundTruthOptions gt;
  CLI::App* g = app.add_subcommand(
      "groundtruth", "Export KITTI ground truth: velodyne depth PNGs (Eigen protocol) and poses");
  g->add_option("--input", gt.input, "KITTI raw drive (or odometry sequence)")->required();
  g->add_option("--calib", gt.calib, "KITTI calibration override");
  g->add_option("--camera", gt.camera, "Camera index (default 2)");
  g->add_option("--convention", gt.convention,
                "Depth value: lidar_forward (published Eigen GT, default) | camera_z");
  g->add_option("--out", gt.out_dir, "Output folder")->required();
  g->add_flag("--overwrite", gt.overwrite, "Allow writing into a non-empty output folder");
  g->add_flag("--lidar-heading", gt.lidar_heading,
              "KITTI raw: register consecutive velodyne scans, compare their direction of travel with the OXTS "
              "poses', and write gt_trajectory_kitti_lidar_heading.txt (OXTS turned by the median yaw difference)");
  g->add_option("--lidar-max-pairs", gt.lidar_max_pairs, "Only the first n scan pairs (0 = all)")
      ->check(CLI::Range(0, 1000000));
  g->add_option("--threads", gt.threads, "CPU threads (scan registration)")->check(CLI::Range(1, 1024));

  movedepth::SynthOptions syn;
  int syn_w = -1, syn_h = -1;
  CLI::App* sy = app.add_subcommand("synth", "Render a synthetic driving sequence (KITTI raw layout, exact GT)");
  sy->add_option("--config", syn.config_path, "Synth YAML (configs/synth_*.yaml)");
  sy->add_option("--seed", syn.seed, "World seed (default 1)");
  sy->add_option("--frames", syn.frames, "Number of frames (default 100)");
  sy->add_option("--width", syn_w, "Image width (overrides the config)");
  sy->add_option("--height", syn_h, "Image height (overrides the config)");
  sy->add_option("--out", syn.out_dir, "Output folder (KITTI date folder; the drive is <out>/synth_sync)")
      ->required();
  sy->add_flag("--overwrite", syn.overwrite, "Allow writing into a non-empty output folder");
  sy->add_flag("!--no-progress", syn.progress, "Do not print progress");

  movedepth::TrainOptions tr;
  CLI::App* t = app.add_subcommand("train", "Self-supervised training (checkpoints, resumable)");
  t->add_option("--config", tr.config_path, "Train YAML (configs/train_*.yaml)")->required();
  t->add_option("--out", tr.out_dir, "Run folder (overrides the config's out_dir)");
  t->add_flag("--resume", tr.resume, "Continue from <out>/last.ckpt");
  t->add_option("--max-steps", tr.max_steps, "Stop after this many steps in this run");
  t->add_flag("!--no-progress", tr.progress, "Do not print progress");
  t->add_option("--threads", tr.threads, "CPU threads of this process (overrides the config's threads)");
  t->add_option("--world-size", tr.world_size, "Data-parallel: number of ranks (default $WORLD_SIZE or 1)");
  t->add_option("--rank", tr.rank, "Data-parallel: this process's rank 0..N-1 (default $RANK or 0)");
  t->add_option("--master", tr.master, "Data-parallel: ADDR:PORT of rank 0's store (default $MASTER_ADDR:$MASTER_PORT or 127.0.0.1:29500)");
  t->add_option("--backend", tr.backend, "Data-parallel backend: auto (default) | gloo | nccl");
  t->add_option("--dist-timeout", tr.dist_timeout_s, "Data-parallel: seconds to wait for a rank (joining, each collective; default 300)");

  movedepth::EvalCommandOptions ev;
  CLI::App* e = AddEval(app, ev);

  movedepth::ExportModelOptions exm;
  CLI::App* xm = app.add_subcommand("export-model", "Turn a (training) checkpoint into an inference checkpoint");
  xm->add_option("--in", exm.in, "Checkpoint to read")->required();
  xm->add_option("--out", exm.out, "Inference checkpoint to write")->required();
  xm->add_flag("!--fp32", exm.half, "Keep float32 weights (default float16)");

  movedepth::ImportOfficialOptions imp;
  CLI::App* io = app.add_subcommand("import-official", "Convert the authors' .pth release into a movedepth checkpoint");
  io->add_option("--dir", imp.dir, "Folder with mono_encoder.pth ... mask_cnn.pth")->required();
  io->add_option("--out", imp.out, "Checkpoint to write")->required();
  io->add_flag("!--fp32", imp.half, "Keep float32 weights (default float16, as export-model)");

  movedepth::EvalDepthOptions ed;
  CLI::App* edc = AddEvalDepth(app, ed);
  movedepth::EvalMapOptions em;
  CLI::App* emc = app.add_subcommand("eval-map", "Map accuracy against the drive's LiDAR scans (KITTI raw)");
  emc->add_option("dir", em.dir, "Output folder of movedepth reconstruct")->required();
  emc->add_option("--input", em.input, "The KITTI raw (or synthetic) drive it was made from")->required();
  emc->add_option("--max-depth", em.max_depth_m, "Ignore LiDAR points farther than this from the camera (m, default 40)");
  emc->add_option("--voxel", em.voxel_m, "Thin the LiDAR reference to one point per voxel (m, default 0.05)");
  emc->add_option("--gt-poses", em.gt_poses,
                  "KITTI-format ground-truth trajectory (one pose per frame of the drive, e.g. groundtruth "
                  "--lidar-heading's) instead of the drive's own OXTS poses");
  emc->add_option("--threads", em.threads, "CPU threads")->check(CLI::Range(1, 1024));
  emc->add_option("--out", em.out, "JSON report to write");

  movedepth::EvalTrajOptions et;
  CLI::App* etc = AddEvalTraj(app, et);

  movedepth::RenderOptions ren;
  CLI::App* rn = app.add_subcommand("render", "Re-render the videos of a reconstruct output folder");
  rn->add_option("dir", ren.dir, "Output folder of movedepth reconstruct")->required();
  rn->add_option("--video", ren.video, "map (fused map along the trajectory, default) | depth (RGB | depth | uncertainty)");
  rn->add_option("--camera", ren.camera, "map camera path: follow (default) | birdseye | orbit");
  rn->add_option("--width", ren.width, "map frame width (default 640)");
  rn->add_option("--height", ren.height, "map frame height / depth panel height (default 360)");
  rn->add_option("--point-size", ren.point_size, "map splat size in pixels (default 2)");
  rn->add_option("--max-points", ren.max_points, "map: thin larger maps to about this many points (default 2000000)");
  rn->add_option("--color", ren.color, "map colouring: rgb (default) | height | depth | uncertainty");
  rn->add_option("--first", ren.first, "first frame (default 0)");
  rn->add_option("--last", ren.last, "last frame, inclusive (default: the last)");
  rn->add_option("--format", ren.format, "mp4 (default) | png (a folder of frames)");
  rn->add_option("--out", ren.out, "video file or PNG folder (default under DIR/videos)");
  rn->add_flag("--overwrite", ren.overwrite, "Replace an existing output");
  rn->add_flag("!--no-progress", ren.progress, "Do not print progress");

  movedepth::ExportOptions exo;
  CLI::App* ex = app.add_subcommand("export", "Export the map (PLY/PCD, voxel grid, crop) and trajectory (KITTI/TUM)");
  ex->add_option("dir", exo.dir, "Output folder of movedepth reconstruct")->required();
  ex->add_option("--cloud", exo.cloud, "Point cloud to write (.ply or .pcd)");
  ex->add_option("--voxel", exo.voxel_m, "Voxel-downsample the map to this size, metres");
  ex->add_option("--crop", exo.crop, "Crop box: xmin ymin zmin xmax ymax zmax (world frame, metres)")->expected(6);
  ex->add_option("--trajectory", exo.trajectory, "Trajectory file to write");
  ex->add_option("--trajectory-format", exo.trajectory_format, "kitti | tum (default tum)");
  ex->add_flag("--overwrite", exo.overwrite, "Replace existing files");

  movedepth::BenchOptions bench;
  CLI::App* bn = app.add_subcommand("bench", "Time the network on one frame pair: each stage and end to end");
  bn->add_option("--profile", bench.profile, "Model profile: lite | paper | official | a profile YAML (random weights)");
  bn->add_option("--model", bench.model, "Or a checkpoint (its profile and weights)");
  bn->add_option("--input", bench.input, "Use the first two frames of this input (default: a random texture)");
  bn->add_option("--iterations", bench.iterations, "Timed frame pairs (default 20)");
  bn->add_option("--warmup", bench.warmup, "Untimed pairs first (default 3)");
  bn->add_option("--threads", bench.threads, "CPU threads (0 = all cores)");
  bn->add_flag("--aten", bench.aten, "ATen's 3-D convolutions instead of oneDNN (the baseline)");
  bn->add_flag("--video", bench.video, "A video: the two frames alternate, each call reusing the last one's features (frames/s)");
  bn->add_option("--out", bench.out, "JSON report to write");
  bn->add_flag("!--no-progress", bench.progress, "Do not print the header line");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // From here on, library output on stderr is kept apart from ours (core/console.h);
  // MOVEDEPTH_RAW_STDERR=1 leaves stderr alone (debugging).
  if (!std::getenv("MOVEDEPTH_RAW_STDERR")) {
    const movedepth::Status captured = movedepth::CaptureLibraryOutput();
    if (!captured.ok()) std::fprintf(stderr, "movedepth: warning: %s\n", captured.message().c_str());
  }

  if (bn->parsed()) return Report(movedepth::RunBench(bench, std::cout));
  if (r->parsed()) return Report(movedepth::RunReconstruct(rec));
  if (ad->parsed()) return Report(movedepth::RunAdapt(adapt));
  if (i->parsed()) {
    if (build_info) {
#ifdef MOVEDEPTH_HAVE_TORCH
      movedepth::ConfigureTorchThreads(0);
      const movedepth::TorchRuntimeInfo t = movedepth::GetTorchRuntimeInfo();
      std::cout << "libtorch:    " << t.version << ", " << t.intra_op_threads << " threads, oneDNN "
                << (t.mkldnn ? "yes" : "no") << ", CUDA devices " << t.cuda_devices << "\n";
#else
      std::cout << "libtorch:    not in this build (MOVEDEPTH_WITH_TORCH=OFF)\n";
#endif
    }
    return Report(movedepth::RunInfo(info, std::cout));
  }
  if (g->parsed()) return Report(movedepth::RunGroundTruth(gt));
  if (io->parsed()) return Report(movedepth::RunImportOfficial(imp));
  if (t->parsed()) return Report(movedepth::RunTrain(tr));
  if (xm->parsed()) return Report(movedepth::RunExportModel(exm));
  if (e->parsed()) {
    for (int a = 0; a < argc; ++a) ev.command_line += (a ? " " : "") + std::string(argv[a]);
    return Report(movedepth::RunEval(ev));
  }
  if (edc->parsed()) return Report(movedepth::RunEvalDepth(ed, std::cout));
  if (emc->parsed()) return Report(movedepth::RunEvalMap(em, std::cout));
  if (rn->parsed()) return Report(movedepth::RunRender(ren));
  if (ex->parsed()) return Report(movedepth::RunExport(exo, std::cout));
  if (etc->parsed()) {
    for (int a = 0; a < argc; ++a) et.command_line += (a ? " " : "") + std::string(argv[a]);
    return Report(movedepth::RunEvalTraj(et, std::cout));
  }
  if (sy->parsed()) {
    if (syn_w >= 0) syn.width = syn_w;
    if (syn_h >= 0) syn.height = syn_h;
    return Report(movedepth::RunSynth(syn));
  }
  return 0;
}

int main(int argc, char** argv) {
  // The long-running commands start again with libgomp's spin count set (core/thread_wait.h):
  // beside another busy process, libgomp's default made a training step 40x slower.
  if (argc > 1) {
    const std::string command = argv[1];
    for (const char* heavy : {"reconstruct", "adapt", "train", "eval", "bench"}) {
      if (command == heavy) movedepth::RestartWithOpenMpSpinCount(argv);
    }
  }
  // The error boundary: an exception no command turned into a Status (LibTorch, filesystem,
  // allocation) is reported as one line, never as a crash.
  int rc = 1;
  // Freed tensors stay in the process (core/allocator.h; MOVEDEPTH_MALLOC=off restores glibc's
  // defaults): before any large allocation.
  movedepth::ConfigureAllocator();
  const movedepth::Status s = movedepth::GuardExceptions("movedepth", [&] {
    rc = Main(argc, argv);
    return movedepth::Status::Ok();
  });
  return s.ok() ? rc : Report(s);
}
