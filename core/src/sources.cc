#include "movedepth/core/sources.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "movedepth/core/file_util.h"
#include "movedepth/core/trajectory_io.h"
#include "text_util.h"

namespace movedepth {
namespace fs = std::filesystem;
namespace {

bool IsImageFile(const fs::path& p) {
  const std::string ext = LowercaseExtension(p.string());
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

bool IsAllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

// Image files of `dir` sorted by name. When every stem is a number the numbers must be consecutive;
// *first_number receives the first one (0 when names are not numeric).
Result<std::vector<std::string>> ListImages(const std::string& dir, int* first_number) {
  if (!IsDirectory(dir)) return NotFound(dir + ": folder does not exist");
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file() && IsImageFile(e.path())) files.push_back(e.path());
  }
  if (ec) return IoError(dir + ": cannot list folder (" + ec.message() + ")");
  if (files.empty()) return NotFound(dir + ": folder has no .png/.jpg images");
  std::sort(files.begin(), files.end());
  const bool numeric = std::all_of(files.begin(), files.end(),
                                   [](const fs::path& p) { return IsAllDigits(p.stem().string()); });
  *first_number = 0;
  if (numeric) {
    std::vector<std::pair<long long, fs::path>> numbered;
    for (const fs::path& p : files) numbered.push_back({std::stoll(p.stem().string()), p});
    std::sort(numbered.begin(), numbered.end());
    for (size_t i = 1; i < numbered.size(); ++i) {
      if (numbered[i].first == numbered[i - 1].first) {
        return ParseError(dir + ": frames " + numbered[i - 1].second.filename().string() + " and " +
                          numbered[i].second.filename().string() + " have the same number");
      }
      if (numbered[i].first != numbered[i - 1].first + 1) {
        return NotFound(dir + ": frame " + std::to_string(numbered[i - 1].first + 1) +
                        " is missing (sequence jumps from " +
                        numbered[i - 1].second.filename().string() + " to " +
                        numbered[i].second.filename().string() + ")");
      }
    }
    *first_number = static_cast<int>(numbered.front().first);
    files.clear();
    for (auto& n : numbered) files.push_back(n.second);
  }
  std::vector<std::string> out;
  for (const fs::path& p : files) out.push_back(p.string());
  return out;
}

Status CheckSize(const cv::Mat& img, const Intrinsics& k, const std::string& what) {
  if (img.cols != k.width || img.rows != k.height) {
    return InvalidArgument(what + " is " + std::to_string(img.cols) + "x" +
                           std::to_string(img.rows) + " but the intrinsics are for " +
                           std::to_string(k.width) + "x" + std::to_string(k.height));
  }
  return Status::Ok();
}

std::string FrameWhere(int index, const std::string& path) {
  return "frame " + std::to_string(index) + " (" + path + ")";
}

std::vector<Pose3> RelativeToFirst(const std::vector<Pose3>& poses, const Pose3& cam_from_ref) {
  std::vector<Pose3> out;
  if (poses.empty()) return out;
  const Pose3 first_inv = poses.front().inverse();
  for (const Pose3& p : poses) out.push_back(cam_from_ref * first_inv * p * cam_from_ref.inverse());
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
std::optional<double> ImageListSource::TimestampOf(int index) const {
  if (index < 0 || index >= NumFrames()) return std::nullopt;
  return images_[index].timestamp_s;
}

Result<Frame> ImageListSource::Read(int index) {
  if (index < 0 || index >= NumFrames()) {
    return OutOfRange(path_ + ": frame " + std::to_string(index) + " is past the end (" +
                      std::to_string(NumFrames()) + " frames)");
  }
  const ImageEntry& e = images_[index];
  Result<cv::Mat> img = ReadColorImage(e.path);
  if (!img.ok()) return img.status().WithContext("frame " + std::to_string(index));
  MOVEDEPTH_RETURN_IF_ERROR(CheckSize(*img, intrinsics_, FrameWhere(index, e.path)));
  Frame f;
  f.index = index;
  f.timestamp_s = e.timestamp_s;
  f.image = std::move(img).value();
  f.source_path = e.path;
  if (!speeds_mps_.empty()) f.speed_mps = speeds_mps_[index];
  return f;
}

// ---------------------------------------------------------------------------------------------
Result<std::unique_ptr<KittiRawSource>> KittiRawSource::Open(const std::string& drive_dir,
                                                             int camera,
                                                             const std::string& calib_dir) {
  if (camera < 0 || camera > 3) {
    return InvalidArgument("KITTI raw camera must be 0..3, got " + std::to_string(camera));
  }
  if (!IsDirectory(drive_dir)) return NotFound(drive_dir + ": KITTI raw drive folder does not exist");
  auto src = std::unique_ptr<KittiRawSource>(new KittiRawSource());
  src->path_ = drive_dir;
  src->drive_dir_ = drive_dir;
  src->camera_ = camera;
  fs::path drive = fs::absolute(fs::path(drive_dir)).lexically_normal();
  if (drive.filename().empty()) drive = drive.parent_path();  // "drive/" names the same folder
  std::string calib_folder = calib_dir.empty() ? drive.parent_path().string() : calib_dir;
  // --calib may name one of the three files (calib_cam_to_cam.txt ...): its folder holds all three.
  if (!calib_dir.empty() && FileExists(calib_dir) && !IsDirectory(calib_dir)) {
    const fs::path file(calib_dir);
    const std::string name = file.filename().string();
    if (name != "calib_cam_to_cam.txt" && name != "calib_velo_to_cam.txt" && name != "calib_imu_to_velo.txt") {
      return InvalidArgument(calib_dir + ": a KITTI raw calibration is a folder with calib_cam_to_cam.txt, "
                             "calib_velo_to_cam.txt and calib_imu_to_velo.txt (or one of those files)");
    }
    calib_folder = file.has_parent_path() ? file.parent_path().string() : ".";
  }
  if (!FileExists(calib_folder + "/calib_cam_to_cam.txt")) {
    return NotFound(calib_folder + "/calib_cam_to_cam.txt: KITTI raw calibration is missing "
                    "(KITTI keeps it in the date folder above the drive; pass --calib DIR or FILE)");
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(src->calib_, ReadKittiRawCalibration(calib_folder));
  src->intrinsics_ = src->calib_.RectifiedIntrinsics(camera);

  const std::string cam_dir = drive_dir + "/image_0" + std::to_string(camera);
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> files,
                             ListImages(cam_dir + "/data", &src->first_number_));
  MOVEDEPTH_ASSIGN_OR_RETURN(
      std::vector<double> times,
      internal::ReadTimestamps(cam_dir + "/timestamps.txt", src->first_number_, files.size(), true));
  for (size_t i = 0; i < files.size(); ++i) src->images_.push_back({files[i], times[i]});
  // The calibration's image size must be the images' (a wrong S_rect_0N would otherwise surface
  // as a decode failure of frame 0). An unreadable first image is left to Read to report.
  if (!files.empty()) {
    const Result<cv::Mat> img = ReadColorImage(files.front());
    const cv::Mat first = img.ok() ? *img : cv::Mat();
    if (!first.empty() && (first.cols != src->intrinsics_.width || first.rows != src->intrinsics_.height)) {
      return InvalidArgument(calib_folder + "/calib_cam_to_cam.txt: S_rect_0" + std::to_string(camera) + " is " +
                             std::to_string(src->intrinsics_.width) + "x" + std::to_string(src->intrinsics_.height) +
                             " but the images are " + std::to_string(first.cols) + "x" + std::to_string(first.rows) +
                             " (" + files.front() + ")");
    }
  }

  const std::string oxts_dir = drive_dir + "/oxts/data";
  if (IsDirectory(oxts_dir)) {
    for (size_t i = 0; i < files.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "/%010d.txt", src->FrameNumber(static_cast<int>(i)));
      MOVEDEPTH_ASSIGN_OR_RETURN(OxtsRecord rec, ReadOxtsRecord(oxts_dir + name));
      src->oxts_.push_back(rec);
      src->speeds_mps_.push_back(rec.vf());
    }
    src->world_from_cam_ = OxtsToWorldFromCam(src->oxts_, src->calib_, camera);
    if (FileExists(drive_dir + "/oxts/timestamps.txt")) {
      MOVEDEPTH_ASSIGN_OR_RETURN(src->oxts_timestamps_s_,
                                 internal::ReadTimestamps(drive_dir + "/oxts/timestamps.txt",
                                                src->first_number_, files.size(), true));
    } else {
      src->oxts_timestamps_s_ = times;
    }
  }
  return src;
}

std::string KittiRawSource::Describe() const {
  std::ostringstream s;
  s << FrameSource::Describe() << ", camera " << camera_ << ", first frame number "
    << first_number_ << (has_oxts() ? ", OXTS poses and speeds" : ", no OXTS");
  return s.str();
}

std::optional<Pose3> KittiRawSource::GroundTruthWorldFromCam(int index) const {
  if (index < 0 || index >= static_cast<int>(world_from_cam_.size())) return std::nullopt;
  return world_from_cam_[index];
}

int KittiRawSource::IndexOfFrameNumber(int number) const {
  const int index = number - first_number_;
  return index >= 0 && index < NumFrames() ? index : -1;
}

std::string KittiRawSource::VelodynePath(int index) const {
  char name[32];
  std::snprintf(name, sizeof(name), "/%010d.bin", FrameNumber(index));
  return drive_dir_ + "/velodyne_points/data" + name;
}

Result<cv::Mat> KittiRawSource::GroundTruthDepth(int index,
                                                 const VelodyneDepthOptions& options) const {
  if (index < 0 || index >= NumFrames()) {
    return OutOfRange(path_ + ": frame " + std::to_string(index) + " is past the end");
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Eigen::Vector4f> scan, ReadVelodyneScan(VelodynePath(index)));
  if (scan.empty()) return NotFound(VelodynePath(index) + ": the velodyne scan is empty (0 points): no ground truth");
  const Eigen::Vector2i size = calib_.s_rect[camera_];
  return VelodyneToDepthMap(scan, calib_, camera_, cv::Size(size.x(), size.y()), options);
}

// ---------------------------------------------------------------------------------------------
Result<std::unique_ptr<KittiOdometrySource>> KittiOdometrySource::Open(
    const std::string& seq_dir, int camera, const std::string& calib_path) {
  if (camera < 0 || camera > 3) {
    return InvalidArgument("KITTI odometry camera must be 0..3, got " + std::to_string(camera));
  }
  if (!IsDirectory(seq_dir)) return NotFound(seq_dir + ": KITTI odometry sequence does not exist");
  auto src = std::unique_ptr<KittiOdometrySource>(new KittiOdometrySource());
  src->path_ = seq_dir;
  src->camera_ = camera;
  const std::string calib = calib_path.empty() ? seq_dir + "/calib.txt" : calib_path;
  if (!FileExists(calib)) return NotFound(calib + ": KITTI odometry calibration is missing");
  MOVEDEPTH_ASSIGN_OR_RETURN(src->calib_, ReadKittiOdometryCalibration(calib));

  int first = 0;
  const std::string image_dir = seq_dir + "/image_" + std::to_string(camera);
  if (!IsDirectory(image_dir)) {
    // Name the cameras the sequence has (grey-only sequences have image_0 and image_1).
    std::string have;
    for (int c = 0; c < 4; ++c) {
      if (IsDirectory(seq_dir + "/image_" + std::to_string(c))) have += (have.empty() ? "" : ", ") + std::to_string(c);
    }
    return NotFound(image_dir + ": camera " + std::to_string(camera) + " is not in this sequence" +
                    (have.empty() ? std::string(" (it has no image_N folder)")
                                  : " (it has camera " + have + ": pass --camera " + have.substr(0, 1) + ")"));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> files, ListImages(image_dir, &first));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> times,
                             internal::ReadTimestamps(seq_dir + "/times.txt", first, files.size(), false));
  for (size_t i = 0; i < files.size(); ++i) src->images_.push_back({files[i], times[i]});
  // The calibration has no image size: take it from the first frame.
  MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat first_img, ReadColorImage(files.front()));
  src->intrinsics_ =
      Intrinsics::FromK(src->calib_.p[camera].leftCols<3>(), first_img.cols, first_img.rows);

  const fs::path seq = fs::absolute(fs::path(seq_dir)).lexically_normal();
  const fs::path seq_clean = seq.filename().empty() ? seq.parent_path() : seq;
  const fs::path poses =
      seq_clean.parent_path().parent_path() / "poses" / (seq_clean.filename().string() + ".txt");
  if (FileExists(poses.string())) {
    src->poses_path_ = poses.string();
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Pose3> world_from_cam0, ReadKittiTrajectory(poses.string()));
    if (world_from_cam0.size() < static_cast<size_t>(first) + files.size()) {
      return ParseError(poses.string() + ": " + std::to_string(world_from_cam0.size()) +
                        " poses for " + std::to_string(first + files.size()) + " frames");
    }
    world_from_cam0.erase(world_from_cam0.begin(), world_from_cam0.begin() + first);
    world_from_cam0.resize(files.size());
    src->world_from_cam_ = RelativeToFirst(world_from_cam0, src->calib_.CamFromCam0(camera));
  }
  return src;
}

std::string KittiOdometrySource::Describe() const {
  return FrameSource::Describe() + ", camera " + std::to_string(camera_) +
         (poses_path_.empty() ? ", no ground truth" : ", ground truth " + poses_path_);
}

std::optional<Pose3> KittiOdometrySource::GroundTruthWorldFromCam(int index) const {
  if (index < 0 || index >= static_cast<int>(world_from_cam_.size())) return std::nullopt;
  return world_from_cam_[index];
}

// ---------------------------------------------------------------------------------------------
Result<std::unique_ptr<ImageFolderSource>> ImageFolderSource::Open(
    const std::string& dir, const std::string& intrinsics_path) {
  if (!IsDirectory(dir)) return NotFound(dir + ": image folder does not exist");
  const std::string yaml = intrinsics_path.empty() ? dir + "/intrinsics.yaml" : intrinsics_path;
  if (!FileExists(yaml)) {
    return NotFound(yaml + ": intrinsics YAML is missing (fx, fy, cx, cy, width, height; "
                    "pass --calib FILE)");
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(IntrinsicsFile k, LoadIntrinsicsYaml(yaml));
  auto src = std::unique_ptr<ImageFolderSource>(new ImageFolderSource());
  src->path_ = dir;
  src->intrinsics_ = k.intrinsics;
  int first = 0;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> files, ListImages(dir, &first));
  std::vector<double> times;
  if (FileExists(dir + "/timestamps.txt")) {
    MOVEDEPTH_ASSIGN_OR_RETURN(times, internal::ReadTimestamps(dir + "/timestamps.txt", 0, files.size(), false));
  } else {
    for (size_t i = 0; i < files.size(); ++i) times.push_back(static_cast<double>(i) / k.fps);
  }
  for (size_t i = 0; i < files.size(); ++i) src->images_.push_back({files[i], times[i]});
  return src;
}

// ---------------------------------------------------------------------------------------------
struct VideoSource::Capture {
  cv::VideoCapture cap;
};

namespace {
// Opens with FFmpeg (no GStreamer probing) while the decoder libraries' own stderr chatter
// ("moov atom not found", backend warnings) is muted: the returned Status says what failed.
bool OpenQuietly(cv::VideoCapture& cap, const std::string& path) {
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  std::fflush(stderr);
  const int saved = ::dup(STDERR_FILENO);
  const int null = ::open("/dev/null", O_WRONLY);
  if (saved >= 0 && null >= 0) ::dup2(null, STDERR_FILENO);
  bool ok = false;
  try {
    ok = cap.open(path, cv::CAP_FFMPEG);
  } catch (const cv::Exception&) {
    ok = false;
  }
  std::fflush(stderr);
  if (saved >= 0) {
    ::dup2(saved, STDERR_FILENO);
    ::close(saved);
  }
  if (null >= 0) ::close(null);
  return ok && cap.isOpened();
}
}  // namespace

VideoSource::VideoSource() : capture_(std::make_unique<Capture>()) {}
VideoSource::~VideoSource() = default;

Result<std::unique_ptr<VideoSource>> VideoSource::Open(const std::string& path,
                                                       const std::string& intrinsics_path) {
  if (!FileExists(path)) return NotFound(path + ": video file does not exist");
  const std::string yaml = intrinsics_path.empty()
                               ? fs::path(path).replace_extension(".yaml").string()
                               : intrinsics_path;
  if (!FileExists(yaml)) {
    return NotFound(yaml + ": intrinsics YAML for the video is missing (pass --calib FILE)");
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(IntrinsicsFile k, LoadIntrinsicsYaml(yaml));
  auto src = std::unique_ptr<VideoSource>(new VideoSource());
  src->path_ = path;
  src->intrinsics_ = k.intrinsics;
  if (!OpenQuietly(src->capture_->cap, path)) {
    return ParseError(path + ": cannot open video (not a video, or no decoder for its codec)");
  }
  const double container_fps = src->capture_->cap.get(cv::CAP_PROP_FPS);
  src->fps_ = (std::isfinite(container_fps) && container_fps > 0) ? container_fps : k.fps;
  src->num_frames_ = std::max(0, static_cast<int>(src->capture_->cap.get(cv::CAP_PROP_FRAME_COUNT)));
  if (src->num_frames_ == 0) return ParseError(path + ": video has no frames");
  return src;
}

std::optional<double> VideoSource::TimestampOf(int index) const {
  if (index < 0 || index >= num_frames_) return std::nullopt;
  return index / fps_;
}

Result<Frame> VideoSource::Read(int index) {
  if (index < 0) return OutOfRange(path_ + ": negative frame index");
  cv::VideoCapture& cap = capture_->cap;
  if (index < next_index_) {
    cap.release();
    if (!OpenQuietly(cap, path_)) return IoError(path_ + ": cannot reopen video");
    next_index_ = 0;
  }
  cv::Mat img;
  while (next_index_ <= index) {
    const bool got = next_index_ < index ? cap.grab() : cap.read(img);
    if (!got) {
      num_frames_ = std::min(num_frames_, next_index_);
      return OutOfRange(path_ + ": frame " + std::to_string(index) +
                        " is past the end of the video (" + std::to_string(next_index_) +
                        " frames decoded)");
    }
    ++next_index_;
  }
  if (img.empty()) return ParseError(path_ + ": frame " + std::to_string(index) + " cannot be decoded");
  if (img.channels() == 1) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  MOVEDEPTH_RETURN_IF_ERROR(CheckSize(img, intrinsics_, FrameWhere(index, path_)));
  Frame f;
  f.index = index;
  f.timestamp_s = index / fps_;
  f.image = img;
  f.source_path = path_;
  return f;
}

}  // namespace movedepth
