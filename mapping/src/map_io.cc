// Streaming PLY / PCD writers (the count comes first, then the points one by one) and the readers
// (cloud_readers.cc). The formats match what PCL writes for the same point type, so PCL and other
// tools read them back.
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "cloud_readers.h"
#include "map_sink.h"
#include "movedepth/core/file_util.h"

namespace movedepth {
namespace {

bool LittleEndian() {
  const uint16_t one = 1;
  uint8_t b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

// One record per point: PLY x y z r g b confidence (19 bytes), PCD x y z rgba confidence (20).
class FileSink : public PointSink {
 public:
  FileSink(std::string path, bool ply) : path_(std::move(path)), ply_(ply) {
    const size_t dot = path_.find_last_of('.');
    tmp_ = path_ + ".tmp." + std::to_string(::getpid()) + path_.substr(dot);
  }
  ~FileSink() override {
    if (f_) std::fclose(f_);
    if (!renamed_) std::remove(tmp_.c_str());
  }
  // Creates the temporary file, so a bad folder is reported before any work is done.
  Status Open() {
    if (!LittleEndian())
      return Unimplemented(path_ + ": writing point clouds needs a little-endian machine");
    f_ = std::fopen(tmp_.c_str(), "wb");
    if (!f_)
      return IoError(
          path_ + ": cannot create point cloud file (does the folder exist and is it writable?)");
    return Status::Ok();
  }
  Status Begin(size_t n) override {
    std::string h;
    if (ply_) {
      h = "ply\nformat binary_little_endian 1.0\ncomment movedepth map: world frame, "
          "metres\nelement vertex " +
          std::to_string(n) +
          "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty "
          "uchar green\n"
          "property uchar blue\nproperty float confidence\nend_header\n";
    } else {
      h = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb "
          "confidence\nSIZE 4 4 4 4 4\n"
          "TYPE F F F U F\nCOUNT 1 1 1 1 1\nWIDTH " +
          std::to_string(n) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(n) +
          "\nDATA binary\n";
    }
    expected_ = n;
    return Put(h.data(), h.size());
  }
  Status Add(const MapPoint& p) override {
    char rec[20];
    std::memcpy(rec, p.position.data(), 12);
    size_t len;
    if (ply_) {
      rec[12] = static_cast<char>(p.r);
      rec[13] = static_cast<char>(p.g);
      rec[14] = static_cast<char>(p.b);
      std::memcpy(rec + 15, &p.confidence, 4);
      len = 19;
    } else {
      const uint32_t rgba =
          0xFF000000u | (uint32_t{p.r} << 16) | (uint32_t{p.g} << 8) | uint32_t{p.b};
      std::memcpy(rec + 12, &rgba, 4);
      std::memcpy(rec + 16, &p.confidence, 4);
      len = 20;
    }
    ++written_;
    return Put(rec, len);
  }
  Status Sync() override {
    if (written_ != expected_) {
      return InvalidArgument(path_ + ": " + std::to_string(written_) +
                             " points written, header says " + std::to_string(expected_));
    }
    const bool ok = std::fflush(f_) == 0 && ::fsync(::fileno(f_)) == 0;
    const bool closed = std::fclose(f_) == 0;
    f_ = nullptr;
    if (!ok || !closed) return IoError(path_ + ": cannot write point cloud (disk full?)");
    return Status::Ok();
  }
  Status End() override {
    if (f_) MOVEDEPTH_RETURN_IF_ERROR(Sync());
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
      return IoError(path_ + ": cannot rename point cloud into place");
    renamed_ = true;
    return Status::Ok();
  }

 private:
  Status Put(const void* data, size_t n) {
    if (std::fwrite(data, 1, n, f_) != n) return IoError(path_ + ": write failed (disk full?)");
    return Status::Ok();
  }
  std::string path_, tmp_;
  bool ply_;
  std::FILE* f_ = nullptr;
  bool renamed_ = false;
  size_t expected_ = 0, written_ = 0;
};

class CollectSink : public PointSink {
 public:
  CollectSink(std::vector<MapPoint>* out, size_t max) : out_(out), max_(max) {}
  Status Begin(size_t n) override {
    out_->clear();
    every_ = max_ > 0 && n > max_ ? (n + max_ - 1) / max_ : 1;
    out_->reserve(n / every_ + 1);
    return Status::Ok();
  }
  Status Add(const MapPoint& p) override {
    if (i_++ % every_ == 0) out_->push_back(p);
    return Status::Ok();
  }
  Status Sync() override { return Status::Ok(); }
  Status End() override { return Status::Ok(); }

 private:
  std::vector<MapPoint>* out_;
  size_t max_, every_ = 1, i_ = 0;
};

Status WriteAll(const std::string& path, const std::vector<MapPoint>& points) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<PointSink> sink, OpenMapFileSink(path));
  MOVEDEPTH_RETURN_IF_ERROR(sink->Begin(points.size()));
  for (const MapPoint& p : points) MOVEDEPTH_RETURN_IF_ERROR(sink->Add(p));
  return sink->End();
}


}  // namespace

Result<std::unique_ptr<PointSink>> OpenMapFileSink(const std::string& path) {
  const std::string e = LowercaseExtension(path);
  if (e != ".ply" && e != ".pcd")
    return InvalidArgument(path + ": a point cloud file must end in .ply or .pcd");
  auto sink = std::make_unique<FileSink>(path, e == ".ply");
  MOVEDEPTH_RETURN_IF_ERROR(sink->Open());
  return std::unique_ptr<PointSink>(std::move(sink));
}

std::unique_ptr<PointSink> VectorSink(std::vector<MapPoint>* out, size_t max_points) {
  return std::make_unique<CollectSink>(out, max_points);
}

Status WritePly(const std::string& path, const std::vector<MapPoint>& points) {
  if (LowercaseExtension(path) != ".ply")
    return InvalidArgument(path + ": a PLY file must end in .ply");
  return WriteAll(path, points);
}

Status WritePcd(const std::string& path, const std::vector<MapPoint>& points) {
  if (LowercaseExtension(path) != ".pcd")
    return InvalidArgument(path + ": a PCD file must end in .pcd");
  return WriteAll(path, points);
}

Result<std::vector<MapPoint>> ReadPly(const std::string& path) {
  if (!FileExists(path)) return NotFound(path + ": point cloud does not exist");
  return GuardExceptions(path, [&] { return internal::ReadPlyPoints(path); });
}

Result<std::vector<MapPoint>> ReadPcd(const std::string& path) {
  if (!FileExists(path)) return NotFound(path + ": point cloud does not exist");
  return GuardExceptions(path, [&] { return internal::ReadPcdPoints(path); });
}

}  // namespace movedepth
