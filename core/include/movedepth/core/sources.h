// The concrete frame sources (see frame_source.h for the interface and OpenFrameSource).
// Use these directly when the extra data of a format is needed (KITTI calibration, OXTS, velodyne).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "movedepth/core/config.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/kitti.h"

namespace movedepth {

// A numbered image file of a folder-based sequence.
struct ImageEntry {
  std::string path;
  double timestamp_s = 0.0;
};

// Base of the folder sources: frames are files decoded on Read().
class ImageListSource : public FrameSource {
 public:
  const std::string& path() const override { return path_; }
  int NumFrames() const override { return static_cast<int>(images_.size()); }
  const Intrinsics& intrinsics() const override { return intrinsics_; }
  Result<Frame> Read(int index) override;
  std::optional<double> TimestampOf(int index) const override;
  const std::vector<ImageEntry>& images() const { return images_; }

 protected:
  std::string path_;
  Intrinsics intrinsics_;
  std::vector<ImageEntry> images_;
  std::vector<double> speeds_mps_;  // per frame when known, else empty
};

// KITTI raw drive: <drive>/image_0N/{data/*.png, timestamps.txt}, <drive>/oxts/, velodyne_points/,
// calibration in the date folder above the drive (or `calib_dir`: that folder, or one of its three
// calib_*.txt files, whose folder is then used). Frames are the rectified
// images of camera N (2 = left colour, 3 = right colour).
class KittiRawSource : public ImageListSource {
 public:
  static Result<std::unique_ptr<KittiRawSource>> Open(const std::string& drive_dir, int camera,
                                                      const std::string& calib_dir = "");
  SourceKind kind() const override { return SourceKind::kKittiRaw; }
  std::string Describe() const override;
  std::optional<Pose3> GroundTruthWorldFromCam(int index) const override;

  int camera() const { return camera_; }
  const KittiRawCalibration& calibration() const { return calib_; }
  bool has_oxts() const { return !oxts_.empty(); }
  const std::vector<OxtsRecord>& oxts() const { return oxts_; }
  // Times of the OXTS records (oxts/timestamps.txt; the image times where that file is absent).
  // GPS/IMU samples are not taken at the image times (steps of 0.10/0.11 s against the camera's
  // 0.1036 s): speeds from pose differences must use these.
  const std::vector<double>& oxts_timestamps_s() const { return oxts_timestamps_s_; }
  // KITTI frame number of frame `index` (the file name's number).
  int FrameNumber(int index) const { return first_number_ + index; }
  // Index of the frame with KITTI frame number `number`, or -1.
  int IndexOfFrameNumber(int number) const;
  // velodyne_points/data/<number>.bin of frame `index` (may not exist: not every frame has one).
  std::string VelodynePath(int index) const;
  // Eigen-protocol sparse GT depth (CV_32F metres) of frame `index` at the rectified image size.
  Result<cv::Mat> GroundTruthDepth(int index, const VelodyneDepthOptions& options = {}) const;

 private:
  int camera_ = 2;
  int first_number_ = 0;
  std::string drive_dir_;
  KittiRawCalibration calib_;
  std::vector<OxtsRecord> oxts_;
  std::vector<double> oxts_timestamps_s_;
  std::vector<Pose3> world_from_cam_;
};

// KITTI odometry sequence: <seq>/{image_0..3/*.png, calib.txt, times.txt}; ground truth from
// <seq>/../../poses/<seq>.txt (the dataset layout) when present. Poses there are
// world_from_cam0; GroundTruthWorldFromCam converts them to the chosen camera.
class KittiOdometrySource : public ImageListSource {
 public:
  static Result<std::unique_ptr<KittiOdometrySource>> Open(const std::string& seq_dir, int camera,
                                                           const std::string& calib_path = "");
  SourceKind kind() const override { return SourceKind::kKittiOdometry; }
  std::string Describe() const override;
  std::optional<Pose3> GroundTruthWorldFromCam(int index) const override;
  const KittiOdometryCalibration& calibration() const { return calib_; }
  const std::string& poses_path() const { return poses_path_; }

 private:
  int camera_ = 2;
  KittiOdometryCalibration calib_;
  std::string poses_path_;
  std::vector<Pose3> world_from_cam_;
};

// A folder of .png/.jpg frames sorted by name, with an intrinsics YAML (`intrinsics_path`, default
// <dir>/intrinsics.yaml) and optional <dir>/timestamps.txt (seconds, one per line); without it
// frame i is at i / fps. Purely numeric names must be consecutive (a gap is reported).
class ImageFolderSource : public ImageListSource {
 public:
  static Result<std::unique_ptr<ImageFolderSource>> Open(const std::string& dir,
                                                         const std::string& intrinsics_path = "");
  SourceKind kind() const override { return SourceKind::kImageFolder; }
};

// A video file decoded with cv::VideoCapture, with an intrinsics YAML (`intrinsics_path`, default
// the video's name with extension .yaml). Timestamps from the container's frame rate (the YAML's
// fps when the container has none). Reading backwards reopens the stream.
class VideoSource : public FrameSource {
 public:
  static Result<std::unique_ptr<VideoSource>> Open(const std::string& path,
                                                   const std::string& intrinsics_path = "");
  ~VideoSource() override;
  SourceKind kind() const override { return SourceKind::kVideo; }
  const std::string& path() const override { return path_; }
  int NumFrames() const override { return num_frames_; }
  const Intrinsics& intrinsics() const override { return intrinsics_; }
  Result<Frame> Read(int index) override;
  std::optional<double> TimestampOf(int index) const override;
  double fps() const { return fps_; }

 private:
  VideoSource();
  struct Capture;
  std::unique_ptr<Capture> capture_;
  std::string path_;
  Intrinsics intrinsics_;
  int num_frames_ = 0;
  int next_index_ = 0;
  double fps_ = 10.0;
};

}  // namespace movedepth
