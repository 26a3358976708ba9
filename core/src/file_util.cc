#include "movedepth/core/file_util.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <vector>

namespace movedepth {

namespace fs = std::filesystem;

Status WriteFileAtomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return IoError(path + ": cannot write (" + std::strerror(errno) + ")");
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const bool flushed = std::fflush(f) == 0 && ::fsync(::fileno(f)) == 0;
  const bool closed = std::fclose(f) == 0;
  if (!(written && flushed && closed)) {
    std::remove(tmp.c_str());
    return IoError(path + ": write failed (" + std::strerror(errno) + ")");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    return IoError(path + ": cannot rename temporary into place (" + why + ")");
  }
  return Status::Ok();
}

Result<std::string> ReadFileBytes(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    const std::string why = std::strerror(errno);
    if (errno == ENOENT) return NotFound(path + ": file does not exist");
    return IoError(path + ": cannot open (" + why + ")");
  }
  // One allocation of the announced size, then whatever a growing file adds.
  struct stat st {};
  std::string bytes;
  if (::fstat(::fileno(f), &st) == 0 && st.st_size > 0) bytes.resize(static_cast<size_t>(st.st_size));
  size_t have = std::fread(bytes.data(), 1, bytes.size(), f);
  bytes.resize(have);
  char buf[1 << 14];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) bytes.append(buf, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) return IoError(path + ": read failed");
  return bytes;
}

Status WriteImageAtomically(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> buf;
  const std::string ext = fs::path(path).extension().string();
  try {
    if (ext.empty() || !cv::imencode(ext, image, buf)) {
      return InvalidArgument(path + ": cannot encode image as '" + ext + "'");
    }
  } catch (const cv::Exception& e) {
    return InvalidArgument(path + ": cannot encode image: " + e.err);
  }
  return WriteFileAtomically(path, std::string(buf.begin(), buf.end()));
}

Status WriteDepthPng(const std::string& path, const cv::Mat& depth_m) {
  if (depth_m.type() != CV_32F) return InvalidArgument(path + ": depth must be CV_32F metres");
  cv::Mat out(depth_m.size(), CV_16U);
  for (int r = 0; r < depth_m.rows; ++r) {
    const float* in = depth_m.ptr<float>(r);
    uint16_t* o = out.ptr<uint16_t>(r);
    for (int c = 0; c < depth_m.cols; ++c) {
      const float d = in[c];
      o[c] = (std::isfinite(d) && d > 0)
                 ? static_cast<uint16_t>(std::min(65535.0f, std::round(d * 256.0f)))
                 : 0;
    }
  }
  return WriteImageAtomically(path, out);
}

namespace {

// A uint16 single-channel PNG as CV_32F, value * scale; `what` names the kind in errors.
Result<cv::Mat> ReadUint16Png(const std::string& path, double scale, const std::string& what) {
  if (!FileExists(path)) return NotFound(path + ": " + what + " does not exist");
  cv::Mat raw = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
  if (raw.empty()) return ParseError(path + ": cannot decode " + what);
  if (raw.type() != CV_16U) return ParseError(path + ": " + what + " must be 16-bit single channel");
  cv::Mat v;
  raw.convertTo(v, CV_32F, scale);
  return v;
}

}  // namespace

Result<cv::Mat> ReadDepthPng(const std::string& path) { return ReadUint16Png(path, 1.0 / 256.0, "depth PNG"); }

Status WriteUnitPng(const std::string& path, const cv::Mat& values) {
  if (values.type() != CV_32F) return InvalidArgument(path + ": unit-interval PNG needs CV_32F values");
  cv::Mat out;
  values.convertTo(out, CV_16U, 65535.0);  // saturating
  return WriteImageAtomically(path, out);
}

Result<cv::Mat> ReadUnitPng(const std::string& path) { return ReadUint16Png(path, 1.0 / 65535.0, "unit-interval PNG"); }

Result<cv::Mat> ReadColorImage(const std::string& path) {
  if (!FileExists(path)) return NotFound(path + ": image does not exist");
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return ParseError(path + ": cannot decode image: " + e.err);
  }
  if (img.empty()) return ParseError(path + ": cannot decode image (corrupt or not an image)");
  return img;
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

bool IsDirectory(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

std::string LowercaseExtension(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

}  // namespace movedepth
