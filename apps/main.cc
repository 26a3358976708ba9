// movedepth: monocular driving video -> depth, metric trajectory, fused map, videos.
// Argument parsing only; the command bodies live in movedepth_commands.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "movedepth/apps/commands.h"

#ifdef MOVEDEPTH_HAVE_TORCH
#include "movedepth/core/torch_runtime.h"
#endif

namespace {

int Report(const movedepth::Status& s) {
  if (s.ok()) return 0;
  std::fprintf(stderr, "movedepth: error: %s\n", s.message().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"movedepth: MOVEDepth monocular depth, metric trajectory, fused map and videos"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "movedepth 0.1.0");

  movedepth::ReconstructOptions rec;
  std::string rec_kind;
  int rec_camera = -1, rec_max = -1, rec_threads = -1;
  CLI::App* r = app.add_subcommand("reconstruct", "Reconstruct a drive: depth, trajectory, map, videos");
  r->add_option("--input", rec.input, "KITTI raw drive, KITTI odometry sequence, image folder or video")
      ->required();
  r->add_option("--calib", rec.calib, "Intrinsics YAML (folders, videos) or KITTI calibration override");
  r->add_option("--model", rec.model, "Network checkpoint (e.g. data_samples/model_lite.ckpt)");
  r->add_option("--profile", rec.expected_profile, "Require a model of this profile (official|paper|lite)");
  r->add_option("--config", rec.config_path, "Reconstruction YAML (see configs/reconstruct.yaml)");
  r->add_option("--out", rec.out_dir, "Output folder")->required();
  r->add_flag("--overwrite", rec.overwrite, "Allow writing into a non-empty output folder");
  r->add_option("--kind", rec_kind, "Input kind: auto|kitti_raw|kitti_odometry|image_folder|video");
  r->add_option("--camera", rec_camera, "KITTI camera index (raw 2|3, odometry 0..3)");
  r->add_option("--max-frames", rec_max, "Use at most this many frames (0 = all)");
  r->add_option("--threads", rec_threads, "CPU threads");
  r->add_flag("!--no-progress", rec.progress, "Do not print progress");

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

  movedepth::EvalCommandOptions ev;
  CLI::App* e = app.add_subcommand("eval", "Evaluate depth (Eigen protocol): mono, MVS fixed range, MVS, fused");
  e->add_option("--model", ev.model, "movedepth checkpoint")->required();
  e->add_option("--input", ev.input, "KITTI raw drive (real or synthetic)")->required();
  e->add_option("--split", ev.split, "Eigen split file: evaluate its frames of this drive");
  e->add_option("--gt", ev.gt, "auto | dense | velodyne");
  e->add_option("--convention", ev.convention, "velodyne GT depth: lidar_forward (published) | camera_z");
  e->add_option("--crop", ev.crop, "auto | garg | none");
  e->add_flag("!--no-median-scaling", ev.median_scaling, "Report without per-image median scaling");
  e->add_option("--stride", ev.stride, "Evaluate every n-th frame (dense GT)");
  e->add_option("--threads", ev.threads, "CPU threads");
  e->add_option("--out", ev.out, "JSON report to write");
  e->add_flag("!--no-progress", ev.progress, "Do not print progress");

  movedepth::ExportModelOptions exm;
  CLI::App* xm = app.add_subcommand("export-model", "Turn a (training) checkpoint into an inference checkpoint");
  xm->add_option("--in", exm.in, "Checkpoint to read")->required();
  xm->add_option("--out", exm.out, "Inference checkpoint to write")->required();
  xm->add_flag("!--fp32", exm.half, "Keep float32 weights (default float16)");

  movedepth::ImportOfficialOptions imp;
  CLI::App* io = app.add_subcommand("import-official", "Convert the authors' .pth release into a movedepth checkpoint");
  io->add_option("--dir", imp.dir, "Folder with mono_encoder.pth ... mask_cnn.pth")->required();
  io->add_option("--out", imp.out, "Checkpoint to write")->required();
  io->add_flag("--half", imp.half, "Store weights as float16");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  if (r->parsed()) {
    if (!rec_kind.empty()) rec.kind = rec_kind;
    if (rec_camera >= 0) rec.camera = rec_camera;
    if (rec_max >= 0) rec.max_frames = rec_max;
    if (rec_threads >= 0) rec.threads = rec_threads;
    return Report(movedepth::RunReconstruct(rec));
  }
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
  if (sy->parsed()) {
    if (syn_w >= 0) syn.width = syn_w;
    if (syn_h >= 0) syn.height = syn_h;
    return Report(movedepth::RunSynth(syn));
  }
  return 0;
}
