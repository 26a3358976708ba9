// The layout of a `movedepth reconstruct` output folder: every file name is written here once,
// and summary.json's input record is written and read through one schema (reconstruct writes it,
// render and export read it).
//
//   depth/NNNNNN.png, uncertainty/NNNNNN.png   per frame (uint16: metres*256, U*65535)
//   frames.csv, trajectory_kitti.txt, trajectory_tum.txt, map.ply, map.pcd
//   videos/depth.mp4, videos/map_flythrough.mp4, summary.json, config_effective.yaml, run.log
//   adapt/model.ckpt, adapt/log.csv, adapt/loss_curve.png   with --adapt
//   (run.log.partial while the run is going on or after it failed)
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/frame_source.h"
#include "movedepth/core/status.h"

namespace movedepth {

class ReconstructLayout {
 public:
  explicit ReconstructLayout(std::string dir) : dir_(std::move(dir)) {}
  const std::string& dir() const { return dir_; }

  // Creates the folder and its subfolders (PrepareOutputDir rules for a non-empty folder). With
  // `overwrite`, every file and folder named here is removed first (an earlier run's outputs, so a
  // failed or shorter run leaves none of them behind); anything else in the folder is kept.
  Status Create(bool overwrite) const;
  // The entries Create(overwrite) removes: the per-frame folders, videos/, adapt/ and the files.
  std::vector<std::string> OwnedEntries() const;

  std::string DepthPng(int frame) const;
  std::string UncertaintyPng(int frame) const;
  std::string FramesCsv() const { return dir_ + "/frames.csv"; }
  std::string TrajectoryKitti() const { return dir_ + "/trajectory_kitti.txt"; }
  std::string TrajectoryTum() const { return dir_ + "/trajectory_tum.txt"; }
  std::string MapPly() const { return dir_ + "/map.ply"; }
  std::string MapPcd() const { return dir_ + "/map.pcd"; }
  std::string VideosDir() const { return dir_ + "/videos"; }
  std::string DepthVideo() const { return VideosDir() + "/depth.mp4"; }
  std::string FlythroughVideo() const { return VideosDir() + "/map_flythrough.mp4"; }
  std::string Summary() const { return dir_ + "/summary.json"; }
  std::string ConfigEffective() const { return dir_ + "/config_effective.yaml"; }
  std::string RunLog() const { return dir_ + "/run.log"; }
  std::string RunLogPartial() const { return dir_ + "/run.log.partial"; }
  std::string AdaptDir() const { return dir_ + "/adapt"; }
  std::string AdaptedModel() const { return AdaptDir() + "/model.ckpt"; }
  std::string AdaptLog() const { return AdaptDir() + "/log.csv"; }
  std::string AdaptLossCurve() const { return AdaptDir() + "/loss_curve.png"; }

 private:
  std::string dir_;
};

// What summary.json says about the input: enough to reopen it (render's depth video).
struct SummaryInput {
  std::string path, calib, description;
  SourceKind kind = SourceKind::kAuto;
  int camera = 2;
  std::vector<int> source_indices;  // input frame index of every output frame
  double fps = 10.0;                // frames per second of the output videos
};

// Reads the input record of `layout`'s summary.json; errors name the file and the field.
Result<SummaryInput> ReadSummaryInput(const ReconstructLayout& layout);

}  // namespace movedepth
