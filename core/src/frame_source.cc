#include "movedepth/core/frame_source.h"

#include <filesystem>

#include "movedepth/core/file_util.h"
#include "movedepth/core/sources.h"

namespace movedepth {
namespace fs = std::filesystem;

const char* SourceKindName(SourceKind kind) {
  switch (kind) {
    case SourceKind::kAuto: return "auto";
    case SourceKind::kKittiRaw: return "kitti_raw";
    case SourceKind::kKittiOdometry: return "kitti_odometry";
    case SourceKind::kImageFolder: return "image_folder";
    case SourceKind::kVideo: return "video";
  }
  return "unknown";
}

Result<SourceKind> ParseSourceKind(const std::string& name) {
  for (SourceKind k : {SourceKind::kAuto, SourceKind::kKittiRaw, SourceKind::kKittiOdometry,
                       SourceKind::kImageFolder, SourceKind::kVideo}) {
    if (name == SourceKindName(k)) return k;
  }
  return InvalidArgument("unknown input kind '" + name +
                         "' (auto | kitti_raw | kitti_odometry | image_folder | video)");
}

std::string FrameSource::Describe() const {
  return std::string(SourceKindName(kind())) + ": " + path() + ", " + std::to_string(NumFrames()) +
         " frames, " + intrinsics().ToString();
}

Result<SourceKind> DetectSourceKind(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return NotFound(path + ": input does not exist");
  if (FileExists(path)) return SourceKind::kVideo;
  for (int cam = 0; cam < 4; ++cam) {
    if (IsDirectory(path + "/image_0" + std::to_string(cam) + "/data")) return SourceKind::kKittiRaw;
  }
  if (FileExists(path + "/times.txt") &&
      (FileExists(path + "/calib.txt") || IsDirectory(path + "/image_2") ||
       IsDirectory(path + "/image_0"))) {
    return SourceKind::kKittiOdometry;
  }
  for (const auto& e : fs::directory_iterator(path, ec)) {
    const std::string ext = LowercaseExtension(e.path().string());
    if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg")) {
      return SourceKind::kImageFolder;
    }
  }
  return NotFound(path + ": not a KITTI raw drive (no image_0N/data), a KITTI odometry sequence "
                  "(no times.txt), nor a folder of .png/.jpg images");
}

Result<std::unique_ptr<FrameSource>> OpenFrameSource(const FrameSourceOptions& o) {
  SourceKind kind = o.kind;
  if (kind == SourceKind::kAuto) {
    MOVEDEPTH_ASSIGN_OR_RETURN(kind, DetectSourceKind(o.path));
  }
  auto up = [](auto result) -> Result<std::unique_ptr<FrameSource>> {
    if (!result.ok()) return result.status();
    return std::unique_ptr<FrameSource>(std::move(result).value());
  };
  switch (kind) {
    case SourceKind::kKittiRaw: return up(KittiRawSource::Open(o.path, o.camera, o.calib_path));
    case SourceKind::kKittiOdometry:
      return up(KittiOdometrySource::Open(o.path, o.camera, o.calib_path));
    case SourceKind::kImageFolder: return up(ImageFolderSource::Open(o.path, o.calib_path));
    case SourceKind::kVideo: return up(VideoSource::Open(o.path, o.calib_path));
    case SourceKind::kAuto: break;
  }
  return InvalidArgument("cannot open input of kind auto");
}

}  // namespace movedepth
