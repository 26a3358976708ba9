#include "movedepth/mapping/fusion.h"

#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <flann/flann.hpp>
#include <limits>
#include <map>
#include <mutex>
#include <unordered_map>

#include "map_sink.h"
#include "movedepth/core/parallel.h"

namespace movedepth {
namespace {

// Weighted sums of one voxel. Positions are offsets (metres) from the voxel's corner, so float
// keeps sub-millimetre precision anywhere in the key range; 28 bytes (the active set of a
// 1242x375 drive holds millions).
struct Voxel {
  float ox = 0, oy = 0, oz = 0, r = 0, g = 0, b = 0, w = 0;
  void Add(const Eigen::Vector3d& offset, double weight, uint8_t red, uint8_t green, uint8_t blue) {
    const float wf = static_cast<float>(weight);
    ox += static_cast<float>(weight * offset.x());
    oy += static_cast<float>(weight * offset.y());
    oz += static_cast<float>(weight * offset.z());
    r += wf * red;
    g += wf * green;
    b += wf * blue;
    w += wf;
  }
  Eigen::Vector3d Position(const Eigen::Vector3d& corner) const {
    return corner + Eigen::Vector3d(ox, oy, oz) / w;
  }
  MapPoint Mean(const Eigen::Vector3d& corner) const {
    return {Position(corner).cast<float>(), static_cast<uint8_t>(std::lround(r / w)),
            static_cast<uint8_t>(std::lround(g / w)), static_cast<uint8_t>(std::lround(b / w)), w};
  }
};

constexpr int64_t kKeyRange = 1 << 20;  // voxel indices per axis: +-1,048,576 (+-105 km at 10 cm)

bool InKeyRange(int64_t x, int64_t y, int64_t z) {
  return std::abs(x) < kKeyRange && std::abs(y) < kKeyRange && std::abs(z) < kKeyRange;
}

int64_t Key(int64_t x, int64_t y, int64_t z) {
  return ((x + kKeyRange) << 42) | ((y + kKeyRange) << 21) | (z + kKeyRange);
}

Eigen::Vector3d Corner(int64_t key, double voxel_m) {
  const int64_t mask = (int64_t{1} << 21) - 1;
  return Eigen::Vector3d(static_cast<double>((key >> 42) - kKeyRange),
                         static_cast<double>(((key >> 21) & mask) - kKeyRange),
                         static_cast<double>((key & mask) - kKeyRange)) *
         voxel_m;
}

Status KeyRangeError(double voxel_m) {
  return InvalidArgument("fusion: the map extends beyond " + std::to_string(kKeyRange) +
                         " voxels of " + std::to_string(voxel_m) +
                         " m from the origin along an axis; use a larger voxel size");
}

using TileKey = std::pair<int64_t, int64_t>;

// Finished points, binned in square x-z tiles. Each tile also lists the points of its neighbours
// within `margin` of it ("near"), so a tile alone answers the neighbour searches of its own
// points. With a spill folder the points live in per-tile files (appended at every Spill) and
// memory holds only the tile directory; without one they stay in memory.
class TileStore {
 public:
  struct Tile {
    std::vector<MapPoint> own, near;  // in memory, or waiting for the next Spill
    size_t own_count = 0;             // memory + disk
    bool own_on_disk = false, near_on_disk = false, dist_on_disk = false;
    std::vector<float> dist;  // mean neighbour distance per own point (memory mode)
    double sum = 0, sq = 0;   // statistics of the finite distances
    size_t valid = 0;
  };

  // `root` empty: memory only. Otherwise the tile files go to a new private folder under root.
  TileStore(double tile, double margin, std::string root)
      : tile_(tile), margin_(margin), root_(std::move(root)) {}
  ~TileStore() {
    if (!dir_.empty()) {
      std::error_code ec;
      std::filesystem::remove_all(dir_, ec);
    }
  }

  void Add(const MapPoint& p) {
    const double x = p.position.x(), z = p.position.z();
    const int64_t tx = static_cast<int64_t>(std::floor(x / tile_)),
                  tz = static_cast<int64_t>(std::floor(z / tile_));
    Tile& t = tiles_[{tx, tz}];
    t.own.push_back(p);
    ++t.own_count;
    if (margin_ <= 0) return;
    const double fx = x - tx * tile_, fz = z - tz * tile_;
    const int lo_x = fx < margin_ ? -1 : 0, hi_x = fx > tile_ - margin_ ? 1 : 0;
    const int lo_z = fz < margin_ ? -1 : 0, hi_z = fz > tile_ - margin_ ? 1 : 0;
    for (int dx = lo_x; dx <= hi_x; ++dx)
      for (int dz = lo_z; dz <= hi_z; ++dz)
        if (dx || dz) tiles_[{tx + dx, tz + dz}].near.push_back(p);
  }

  // Spill mode: appends every tile's waiting points to its files.
  Status Spill() {
    if (root_.empty()) return Status::Ok();
    if (dir_.empty()) {
      // A fresh folder of our own (mkdtemp): never one a killed run left behind.
      std::error_code ec;
      std::filesystem::create_directories(root_, ec);
      std::string templ = root_ + "/.movedepth_fusion_XXXXXX";
      if (ec || ::mkdtemp(templ.data()) == nullptr) {
        return IoError(root_ + ": cannot create a fusion spill folder there (" +
                       (ec ? ec.message() : std::string(std::strerror(errno))) + ")");
      }
      dir_ = templ;
    }
    for (auto& [key, t] : tiles_) {
      for (bool near : {false, true}) {
        std::vector<MapPoint>& buf = near ? t.near : t.own;
        if (buf.empty()) continue;
        MOVEDEPTH_RETURN_IF_ERROR(
            Append(File(key, near ? "near" : "own"), buf.data(), buf.size() * sizeof(MapPoint)));
        (near ? t.near_on_disk : t.own_on_disk) = true;
        std::vector<MapPoint>().swap(buf);
      }
    }
    return Status::Ok();
  }

  std::map<TileKey, Tile>& tiles() { return tiles_; }

  Result<std::vector<MapPoint>> Points(const TileKey& key, bool near) const {
    const Tile& t = tiles_.at(key);
    std::vector<MapPoint> out;
    if (near ? t.near_on_disk : t.own_on_disk) {
      MOVEDEPTH_RETURN_IF_ERROR(ReadAll(File(key, near ? "near" : "own"), &out));
    }
    const std::vector<MapPoint>& mem = near ? t.near : t.own;
    out.insert(out.end(), mem.begin(), mem.end());
    return out;
  }

  Status PutDistances(const TileKey& key, std::vector<float> d) {
    Tile& t = tiles_.at(key);
    if (root_.empty()) {
      t.dist = std::move(d);
      return Status::Ok();
    }
    t.dist_on_disk = true;
    return Append(File(key, "dist"), d.data(), d.size() * sizeof(float));
  }

  Result<std::vector<float>> Distances(const TileKey& key) const {
    const Tile& t = tiles_.at(key);
    if (!t.dist_on_disk) return t.dist;
    std::vector<float> d;
    MOVEDEPTH_RETURN_IF_ERROR(ReadAll(File(key, "dist"), &d));
    return d;
  }

  // Frees a tile's points and distances (after it has been written out).
  void Drop(const TileKey& key) {
    Tile& t = tiles_.at(key);
    std::vector<MapPoint>().swap(t.own);
    std::vector<MapPoint>().swap(t.near);
    std::vector<float>().swap(t.dist);
    if (!dir_.empty()) {
      for (const char* kind : {"own", "near", "dist"}) std::remove(File(key, kind).c_str());
    }
  }

 private:
  std::string File(const TileKey& k, const char* kind) const {
    return dir_ + "/" + std::to_string(k.first) + "_" + std::to_string(k.second) + "." + kind;
  }
  static Status Append(const std::string& path, const void* data, size_t bytes) {
    std::FILE* f = std::fopen(path.c_str(), "ab");
    if (!f) return IoError(path + ": cannot open fusion spill file");
    const bool ok = std::fwrite(data, 1, bytes, f) == bytes;
    if (std::fclose(f) != 0 || !ok)
      return IoError(path + ": cannot write fusion spill file (disk full?)");
    return Status::Ok();
  }
  template <typename T>
  static Status ReadAll(const std::string& path, std::vector<T>* out) {
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(path, ec);
    if (ec || bytes % sizeof(T) != 0)
      return IoError(path + ": fusion spill file is missing or truncated");
    out->resize(bytes / sizeof(T));
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return IoError(path + ": cannot open fusion spill file");
    const bool ok = std::fread(out->data(), 1, bytes, f) == bytes;
    std::fclose(f);
    if (!ok) return IoError(path + ": cannot read fusion spill file");
    return Status::Ok();
  }

  double tile_, margin_;
  std::string root_, dir_;  // dir_: the private folder, once created
  std::map<TileKey, Tile> tiles_;
};

// PCL's statistic for each of `own`: the mean distance to its k nearest neighbours among own and
// near; +inf where there are fewer than k neighbours. One FLANN kd-tree (the index and search
// parameters PCL's KdTreeFLANN uses) queried in blocks: per-point queries through PCL enter an
// OpenMP region each, which costs more than the search on these machines.
std::vector<float> MeanNeighbourDistances(const std::vector<MapPoint>& own,
                                          const std::vector<MapPoint>& near, int k) {
  std::vector<float> mean(own.size(), std::numeric_limits<float>::infinity());
  const size_t n = own.size() + near.size();
  if (n < static_cast<size_t>(k) + 1) return mean;
  std::vector<float> xyz;
  xyz.reserve(3 * n);
  for (const std::vector<MapPoint>* v : {&own, &near})
    for (const MapPoint& p : *v) xyz.insert(xyz.end(), p.position.data(), p.position.data() + 3);
  flann::Index<flann::L2_Simple<float>> index(flann::Matrix<float>(xyz.data(), n, 3),
                                              flann::KDTreeSingleIndexParams(15));
  index.buildIndex();
  flann::SearchParams params(-1, 0.0f, true);
  params.cores = 1;
  constexpr size_t kBlock = 1 << 15;
  const size_t kk = static_cast<size_t>(k) + 1;
  std::vector<int> idx(kBlock * kk);
  std::vector<float> sq(kBlock * kk);
  for (size_t first = 0; first < own.size(); first += kBlock) {
    const size_t m = std::min(kBlock, own.size() - first);
    flann::Matrix<int> im(idx.data(), m, kk);
    flann::Matrix<float> dm(sq.data(), m, kk);
    index.knnSearch(flann::Matrix<float>(xyz.data() + 3 * first, m, 3), im, dm, kk, params);
    for (size_t j = 0; j < m; ++j) {
      double sum = 0;
      for (size_t q = 1; q < kk; ++q) sum += std::sqrt(static_cast<double>(sq[j * kk + q]));
      mean[first + j] = static_cast<float>(sum / k);
    }
  }
  return mean;
}

}  // namespace

struct MapFuser::Impl {
  FusionOptions o;
  std::unordered_map<int64_t, Voxel> active;
  std::unique_ptr<TileStore> store;
  int frames = 0;
  bool finalized = false;
  Status error = Status::Ok();  // invalid options, or a failed spill: the fuser is unusable

  Status Usable() const {
    if (!error.ok()) return error;
    if (finalized) return InvalidArgument("fusion: the map was already finalized");
    return Status::Ok();
  }
  // Remembers the first failure of a step that changes the state (a spill may be half written).
  Status Keep(Status s) {
    if (!s.ok() && error.ok())
      error = Status(s.code(), s.message() + " (the fuser cannot continue after this)");
    return s;
  }

  bool tiled_sor() const { return o.outlier_neighbours > 0 && o.outlier_tile_m > 0; }

  Status Flush(const Eigen::Vector3d& cam, bool all) {
    for (auto it = active.begin(); it != active.end();) {
      const Eigen::Vector3d corner = Corner(it->first, o.voxel_m);
      if (all || (it->second.Position(corner) - cam).norm() > o.flush_distance_m) {
        store->Add(it->second.Mean(corner));
        it = active.erase(it);
      } else {
        ++it;
      }
    }
    return store->Spill();
  }

  // The neighbour statistics of one tile's points, kept with the tile. Tiles are independent:
  // each call reads and writes its own tile (and its own files) only.
  Status TileDistances(const TileKey& key) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> own, store->Points(key, false));
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> near, store->Points(key, true));
    std::vector<float> d = MeanNeighbourDistances(own, near, o.outlier_neighbours);
    TileStore::Tile& t = store->tiles().at(key);
    for (float v : d) {
      if (!std::isfinite(v)) continue;
      t.sum += v;
      t.sq += static_cast<double>(v) * v;
      ++t.valid;
    }
    return store->PutDistances(key, std::move(d));
  }

  // Pass 1 of the tiled outlier removal: every tile's distances, in parallel; returns the limit.
  Result<float> TiledLimit() {
    std::vector<TileKey> keys;
    for (const auto& kv : store->tiles())
      if (kv.second.own_count > 0) keys.push_back(kv.first);
    std::mutex mu;
    Status first_error = Status::Ok();
    std::atomic<bool> failed{false};
    ParallelFor(keys.size(), o.threads, [&](size_t i) {
      if (failed) return;  // after an error, the remaining tiles are skipped
      Status s;
      try {
        s = TileDistances(keys[i]);
      } catch (const std::exception& e) {  // bad_alloc, FLANN: a Status, not std::terminate
        s = IoError(std::string("fusion: outlier removal failed: ") + e.what());
      }
      if (s.ok()) return;
      std::lock_guard<std::mutex> lock(mu);
      if (first_error.ok()) first_error = s;
      failed = true;
    });
    MOVEDEPTH_RETURN_IF_ERROR(first_error);
    double sum = 0, sq = 0;
    size_t valid = 0;
    for (const TileKey& k : keys) {  // in key order: the same limit on every run
      const TileStore::Tile& t = store->tiles().at(k);
      sum += t.sum;
      sq += t.sq;
      valid += t.valid;
    }
    if (valid < 2) return -std::numeric_limits<float>::infinity();  // nothing has k neighbours
    const double mean = sum / valid;
    const double sd = std::sqrt(std::max(0.0, (sq - sum * sum / valid) / (valid - 1)));
    return static_cast<float>(mean + o.outlier_std * sd);
  }

  // Whole-map PCL StatisticalOutlierRemoval (outlier_tile_m = 0): holds the map in memory.
  Status EmitWholeMapPcl(const std::vector<PointSink*>& sinks, size_t* kept) {
    std::vector<MapPoint> all;
    for (const auto& kv : store->tiles()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> own, store->Points(kv.first, false));
      all.insert(all.end(), own.begin(), own.end());
    }
    pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
    for (const MapPoint& p : all)
      cloud->push_back(pcl::PointXYZ(p.position.x(), p.position.y(), p.position.z()));
    pcl::Indices keep;
    if (all.size() > static_cast<size_t>(o.outlier_neighbours)) {
      pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
      sor.setInputCloud(cloud);
      sor.setMeanK(o.outlier_neighbours);
      sor.setStddevMulThresh(o.outlier_std);
      sor.filter(keep);
    } else {
      for (size_t i = 0; i < all.size(); ++i) keep.push_back(static_cast<int>(i));
    }
    for (PointSink* s : sinks) MOVEDEPTH_RETURN_IF_ERROR(s->Begin(keep.size()));
    for (auto i : keep)
      for (PointSink* s : sinks) MOVEDEPTH_RETURN_IF_ERROR(s->Add(all[i]));
    *kept = keep.size();
    return Status::Ok();
  }

  // Tiled outlier removal (or none) and every kept point, tile by tile, into the sinks.
  Status EmitTiles(const std::vector<PointSink*>& sinks, size_t total, MapSummary* summary, size_t* kept) {
    using Clock = std::chrono::steady_clock;
    const bool sor = tiled_sor() && total > static_cast<size_t>(o.outlier_neighbours);
    float limit = std::numeric_limits<float>::infinity();
    *kept = total;
    if (sor) {
      const auto t0 = Clock::now();
      MOVEDEPTH_ASSIGN_OR_RETURN(limit, TiledLimit());
      summary->outlier_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      *kept = 0;  // the files' headers need the count first
      for (const auto& kv : store->tiles()) {
        MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<float> d, store->Distances(kv.first));
        for (float v : d) *kept += v <= limit;
      }
    }
    for (PointSink* s : sinks) MOVEDEPTH_RETURN_IF_ERROR(s->Begin(*kept));
    for (const auto& kv : store->tiles()) {
      MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> own, store->Points(kv.first, false));
      std::vector<float> d(own.size(), 0.0f);
      if (sor) {
        MOVEDEPTH_ASSIGN_OR_RETURN(d, store->Distances(kv.first));
        if (d.size() != own.size()) return IoError("fusion: spill files of a tile disagree in length");
      }
      for (size_t i = 0; i < own.size(); ++i) {
        if (!(d[i] <= limit)) continue;
        for (PointSink* s : sinks) MOVEDEPTH_RETURN_IF_ERROR(s->Add(own[i]));
      }
      store->Drop(kv.first);
    }
    return Status::Ok();
  }

  // Finishes every voxel, removes outliers and streams the map into the sinks.
  Status Emit(const std::vector<PointSink*>& sinks, MapSummary* summary) {
    MOVEDEPTH_RETURN_IF_ERROR(Usable());
    finalized = true;
    MOVEDEPTH_RETURN_IF_ERROR(Keep(Flush(Eigen::Vector3d::Zero(), true)));
    size_t total = 0;
    for (const auto& kv : store->tiles()) {
      total += kv.second.own_count;
      summary->tiles += kv.second.own_count > 0;
      summary->largest_tile_points = std::max(summary->largest_tile_points, kv.second.own_count);
    }
    const auto t = std::chrono::steady_clock::now();
    size_t kept = 0;
    if (o.outlier_neighbours > 0 && !tiled_sor()) {
      MOVEDEPTH_RETURN_IF_ERROR(EmitWholeMapPcl(sinks, &kept));
    } else {
      MOVEDEPTH_RETURN_IF_ERROR(EmitTiles(sinks, total, summary, &kept));
    }
    for (PointSink* s : sinks) MOVEDEPTH_RETURN_IF_ERROR(s->Sync());  // all complete before any replaces a file
    for (PointSink* s : sinks) MOVEDEPTH_RETURN_IF_ERROR(s->End());
    summary->write_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count() - summary->outlier_seconds;
    summary->points = kept;
    summary->outliers_removed = total - kept;
    return Status::Ok();
  }
};

Status ValidateFusionOptions(const FusionOptions& o) {
  auto bad = [](const std::string& what) { return InvalidArgument("fusion options: " + what); };
  if (!(o.voxel_m > 0)) return bad("voxel_m must be > 0");
  if (!(o.min_depth_m >= 0 && o.max_depth_m > o.min_depth_m))
    return bad("need 0 <= min_depth_m < max_depth_m");
  if (o.pixel_stride < 1) return bad("pixel_stride must be >= 1");
  if (!(o.flush_distance_m > 0)) return bad("flush_distance_m must be > 0");
  if (o.outlier_neighbours < 0) return bad("outlier_neighbours must be >= 0");
  if (o.outlier_neighbours > 0 && !(o.outlier_std > 0)) return bad("outlier_std must be > 0");
  if (!(o.outlier_tile_m >= 0)) return bad("outlier_tile_m must be >= 0");
  if (o.outlier_tile_m > 0 && !(o.outlier_margin_m >= 0 && o.outlier_margin_m < o.outlier_tile_m)) {
    return bad("outlier_margin_m must be in [0, outlier_tile_m)");
  }
  if (o.threads < 1) return bad("threads must be >= 1");
  return Status::Ok();
}

MapFuser::MapFuser(const FusionOptions& o) : impl_(std::make_unique<Impl>()) {
  impl_->o = o;
  impl_->error = ValidateFusionOptions(o);
  const double tile = o.outlier_tile_m > 0 ? o.outlier_tile_m : 40.0;
  impl_->store =
      std::make_unique<TileStore>(tile, impl_->tiled_sor() ? o.outlier_margin_m : 0.0, o.spill_dir);
}
MapFuser::~MapFuser() = default;
size_t MapFuser::active_voxels() const { return impl_->active.size(); }

Status MapFuser::AddFrame(const cv::Mat& depth, const cv::Mat& unc, const cv::Mat& bgr,
                          const Intrinsics& k, const Pose3& world_from_cam) {
  MOVEDEPTH_RETURN_IF_ERROR(impl_->Usable());
  if (!world_from_cam.matrix().allFinite())
    return InvalidArgument("fusion: world_from_cam is not finite");
  if (depth.type() != CV_32F || bgr.type() != CV_8UC3 || depth.size() != bgr.size() ||
      (!unc.empty() && (unc.type() != CV_32F || unc.size() != depth.size()))) {
    return InvalidArgument(
        "fusion: depth (CV_32F), uncertainty (CV_32F) and colour (CV_8UC3) must match in size");
  }
  if (k.width != depth.cols || k.height != depth.rows)
    return InvalidArgument("fusion: intrinsics do not match the depth size");
  const FusionOptions& o = impl_->o;
  const double inv_voxel = 1.0 / o.voxel_m;
  for (int v = 0; v < depth.rows; v += o.pixel_stride) {
    for (int u = 0; u < depth.cols; u += o.pixel_stride) {
      const float z = depth.at<float>(v, u);
      if (!(z >= o.min_depth_m && z <= o.max_depth_m)) continue;
      const float uu = unc.empty() ? 0.0f : unc.at<float>(v, u);
      if (uu > o.max_uncertainty) continue;
      const double w = o.confidence_weighting ? (1.0 - uu) / (static_cast<double>(z) * z) : 1.0;
      if (!(w > 0)) continue;
      const Eigen::Vector3d x = world_from_cam * k.Unproject(u, v, z);
      const int64_t ix = static_cast<int64_t>(std::floor(x.x() * inv_voxel));
      const int64_t iy = static_cast<int64_t>(std::floor(x.y() * inv_voxel));
      const int64_t iz = static_cast<int64_t>(std::floor(x.z() * inv_voxel));
      if (!InKeyRange(ix, iy, iz)) return KeyRangeError(o.voxel_m);
      const cv::Vec3b c = bgr.at<cv::Vec3b>(v, u);
      impl_->active[Key(ix, iy, iz)].Add(x - Eigen::Vector3d(ix, iy, iz) * o.voxel_m, w, c[2], c[1],
                                         c[0]);
    }
  }
  if (++impl_->frames % 10 == 0)
    return impl_->Keep(impl_->Flush(world_from_cam.translation(), false));
  return Status::Ok();
}

Result<std::vector<MapPoint>> MapFuser::Finalize() {
  std::vector<MapPoint> out;
  std::unique_ptr<PointSink> sink = VectorSink(&out);
  MapSummary summary;
  MOVEDEPTH_RETURN_IF_ERROR(impl_->Emit({sink.get()}, &summary));
  return out;
}

Result<MapSummary> MapFuser::FinalizeToFiles(const std::vector<std::string>& paths,
                                             std::vector<MapPoint>* sample, size_t sample_max) {
  std::vector<std::unique_ptr<PointSink>> owned;
  for (const std::string& p : paths) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<PointSink> s, OpenMapFileSink(p));
    owned.push_back(std::move(s));
  }
  if (sample) owned.push_back(VectorSink(sample, sample_max));
  std::vector<PointSink*> sinks;
  for (auto& s : owned) sinks.push_back(s.get());
  MapSummary summary;
  MOVEDEPTH_RETURN_IF_ERROR(impl_->Emit(sinks, &summary));
  return summary;
}

Result<std::vector<MapPoint>> DownsampleMap(const std::vector<MapPoint>& points, double voxel_m) {
  if (!(voxel_m > 0))
    return InvalidArgument("voxel size must be > 0 m, got " + std::to_string(voxel_m));
  const double inv = 1.0 / voxel_m;
  std::unordered_map<int64_t, Voxel> voxels;
  voxels.reserve(points.size() / 4 + 1);
  std::vector<int64_t> order;  // first-seen order keeps the output deterministic
  for (const MapPoint& p : points) {
    if (!p.position.allFinite()) continue;
    const int64_t ix = static_cast<int64_t>(std::floor(p.position.x() * inv));
    const int64_t iy = static_cast<int64_t>(std::floor(p.position.y() * inv));
    const int64_t iz = static_cast<int64_t>(std::floor(p.position.z() * inv));
    if (!InKeyRange(ix, iy, iz)) return KeyRangeError(voxel_m);
    const int64_t key = Key(ix, iy, iz);
    auto [it, fresh] = voxels.try_emplace(key);
    if (fresh) order.push_back(key);
    const double w = p.confidence > 0 ? p.confidence : 1e-12;
    it->second.Add(p.position.cast<double>() - Eigen::Vector3d(ix, iy, iz) * voxel_m, w, p.r, p.g,
                   p.b);
  }
  std::vector<MapPoint> out;
  out.reserve(order.size());
  for (int64_t key : order) {
    out.push_back(voxels.at(key).Mean(Corner(key, voxel_m)));
  }
  return out;
}

std::vector<MapPoint> CropMap(const std::vector<MapPoint>& points, const Eigen::Vector3f& min,
                              const Eigen::Vector3f& max) {
  std::vector<MapPoint> out;
  for (const MapPoint& p : points) {
    if ((p.position.array() >= min.array()).all() && (p.position.array() <= max.array()).all())
      out.push_back(p);
  }
  return out;
}

}  // namespace movedepth
