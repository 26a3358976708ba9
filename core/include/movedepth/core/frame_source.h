// Frame sources: every way frames enter the system, behind one interface.
//
//   kitti_raw       a KITTI raw drive folder (.../2011_09_26/2011_09_26_drive_0013_sync)
//   kitti_odometry  a KITTI odometry sequence folder (.../sequences/00)
//   image_folder    a folder of PNG/JPEG frames + an intrinsics YAML (see intrinsics_file.h)
//   video           a video file readable by cv::VideoCapture + an intrinsics YAML
//
// Sources are opened eagerly (layout, calibration, timestamps are checked at Open) and decode
// pixels lazily in Read(). Errors name the file or frame. A source is not thread-safe; open one
// per thread.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "movedepth/core/camera.h"
#include "movedepth/core/frame.h"
#include "movedepth/core/pose.h"
#include "movedepth/core/status.h"

namespace movedepth {

enum class SourceKind { kAuto, kKittiRaw, kKittiOdometry, kImageFolder, kVideo };
const char* SourceKindName(SourceKind kind);
// Accepts "auto", "kitti_raw", "kitti_odometry", "image_folder", "video".
Result<SourceKind> ParseSourceKind(const std::string& name);

class FrameSource {
 public:
  virtual ~FrameSource() = default;

  virtual SourceKind kind() const = 0;
  virtual const std::string& path() const = 0;
  // Number of frames. Exact for folders; for videos the container's count, which may be off by a
  // few: reading past the real end returns kOutOfRange.
  virtual int NumFrames() const = 0;
  // Intrinsics of the frames as stored (native resolution).
  virtual const Intrinsics& intrinsics() const = 0;
  // Decodes frame `index` (0-based). Fails with a message naming the file (missing, corrupt, size
  // not matching the intrinsics) or kOutOfRange past the end.
  virtual Result<Frame> Read(int index) = 0;
  // The timestamp (seconds) Read(index) gives, without decoding the frame; nullopt where the
  // source cannot tell (index out of range).
  virtual std::optional<double> TimestampOf(int index) const = 0;
  // Ground-truth world_from_cam of frame `index` where the source has it (KITTI raw via OXTS,
  // odometry via poses/NN.txt), metres, world = the camera at frame 0.
  virtual std::optional<Pose3> GroundTruthWorldFromCam(int /*index*/) const { return std::nullopt; }
  // One line describing the source for logs ("kitti_raw: <path>, 144 frames, camera 2, ...").
  virtual std::string Describe() const;
};

struct FrameSourceOptions {
  std::string path;                 // folder or video file
  SourceKind kind = SourceKind::kAuto;
  std::string calib_path;           // intrinsics YAML (folders, videos); for KITTI an override of
                                    // the calibration folder (raw) or calib.txt (odometry)
  int camera = 2;                   // KITTI camera: raw 2|3, odometry 0..3
};

// Detects the kind of `path` (when kind is kAuto) and opens it.
Result<std::unique_ptr<FrameSource>> OpenFrameSource(const FrameSourceOptions& options);

// The kind `path` looks like, or an error saying why none fits.
Result<SourceKind> DetectSourceKind(const std::string& path);

}  // namespace movedepth
