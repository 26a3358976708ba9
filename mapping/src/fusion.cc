#define PCL_NO_PRECOMPILE
#include "movedepth/mapping/fusion.h"

#include <pcl/console/print.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/io/pcd_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <thread>
#include <unordered_map>

#include "movedepth/core/file_util.h"

namespace movedepth {
namespace pcl_types {
struct EIGEN_ALIGN16 PointXYZRGBC {
  PCL_ADD_POINT4D;
  PCL_ADD_RGB;
  float confidence;
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};
}  // namespace pcl_types
}  // namespace movedepth

POINT_CLOUD_REGISTER_POINT_STRUCT(movedepth::pcl_types::PointXYZRGBC,
                                  (float, x, x)(float, y, y)(float, z, z)(float, rgb, rgb)(float, confidence, confidence))

namespace movedepth {
namespace {

using Cloud = pcl::PointCloud<pcl_types::PointXYZRGBC>;

struct Voxel {
  double wx = 0, wy = 0, wz = 0, wr = 0, wg = 0, wb = 0, w = 0;
};

constexpr int64_t kKeyRange = 1 << 20;  // voxel indices per axis: +-1,048,576 (+-105 km at 10 cm)

bool InKeyRange(int64_t x, int64_t y, int64_t z) {
  return std::abs(x) < kKeyRange && std::abs(y) < kKeyRange && std::abs(z) < kKeyRange;
}

int64_t Key(int64_t x, int64_t y, int64_t z) {
  return ((x + kKeyRange) << 42) | ((y + kKeyRange) << 21) | (z + kKeyRange);
}

Status KeyRangeError(double voxel_m) {
  return InvalidArgument("fusion: the map extends beyond " + std::to_string(kKeyRange) + " voxels of " +
                         std::to_string(voxel_m) + " m from the origin along an axis; use a larger voxel size");
}

Cloud::Ptr ToCloud(const std::vector<MapPoint>& pts) {
  Cloud::Ptr c(new Cloud);
  c->reserve(pts.size());
  for (const MapPoint& p : pts) {
    pcl_types::PointXYZRGBC q;
    q.x = p.position.x();
    q.y = p.position.y();
    q.z = p.position.z();
    q.r = p.r;
    q.g = p.g;
    q.b = p.b;
    q.a = 255;
    q.confidence = p.confidence;
    c->push_back(q);
  }
  return c;
}

std::vector<MapPoint> FromCloud(const Cloud& c) {
  std::vector<MapPoint> out;
  out.reserve(c.size());
  for (const auto& q : c) out.push_back({Eigen::Vector3f(q.x, q.y, q.z), q.r, q.g, q.b, q.confidence});
  return out;
}

template <typename WriteFn>
Status AtomicPcl(const std::string& path, WriteFn write) {
  const std::string ext = path.substr(path.find_last_of('.'));
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + ext;
  if (write(tmp) != 0) {
    std::remove(tmp.c_str());
    return IoError(path + ": cannot write point cloud");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return IoError(path + ": cannot rename point cloud into place");
  }
  return Status::Ok();
}

}  // namespace

struct MapFuser::Impl {
  FusionOptions o;
  std::unordered_map<int64_t, Voxel> active;
  std::vector<MapPoint> finished;
  int frames = 0;

  void Flush(const Eigen::Vector3d& cam, bool all) {
    for (auto it = active.begin(); it != active.end();) {
      const Voxel& v = it->second;
      const Eigen::Vector3d p(v.wx / v.w, v.wy / v.w, v.wz / v.w);
      if (all || (p - cam).norm() > o.flush_distance_m) {
        finished.push_back({p.cast<float>(), static_cast<uint8_t>(std::lround(v.wr / v.w)),
                            static_cast<uint8_t>(std::lround(v.wg / v.w)), static_cast<uint8_t>(std::lround(v.wb / v.w)),
                            static_cast<float>(v.w)});
        it = active.erase(it);
      } else {
        ++it;
      }
    }
  }
};

MapFuser::MapFuser(const FusionOptions& o) : impl_(std::make_unique<Impl>()) { impl_->o = o; }
MapFuser::~MapFuser() = default;
size_t MapFuser::active_voxels() const { return impl_->active.size(); }

Status MapFuser::AddFrame(const cv::Mat& depth, const cv::Mat& unc, const cv::Mat& bgr, const Intrinsics& k,
                          const Pose3& world_from_cam) {
  if (depth.type() != CV_32F || bgr.type() != CV_8UC3 || depth.size() != bgr.size() ||
      (!unc.empty() && (unc.type() != CV_32F || unc.size() != depth.size()))) {
    return InvalidArgument("fusion: depth (CV_32F), uncertainty (CV_32F) and colour (CV_8UC3) must match in size");
  }
  if (k.width != depth.cols || k.height != depth.rows) return InvalidArgument("fusion: intrinsics do not match the depth size");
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
      const int64_t key = Key(ix, iy, iz);
      Voxel& vx = impl_->active[key];
      const cv::Vec3b c = bgr.at<cv::Vec3b>(v, u);
      vx.wx += w * x.x();
      vx.wy += w * x.y();
      vx.wz += w * x.z();
      vx.wb += w * c[0];
      vx.wg += w * c[1];
      vx.wr += w * c[2];
      vx.w += w;
    }
  }
  if (++impl_->frames % 10 == 0) impl_->Flush(world_from_cam.translation(), false);
  return Status::Ok();
}

Result<std::vector<MapPoint>> DownsampleMap(const std::vector<MapPoint>& points, double voxel_m) {
  if (!(voxel_m > 0)) return InvalidArgument("voxel size must be > 0 m, got " + std::to_string(voxel_m));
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
    Voxel& v = it->second;
    const double w = p.confidence > 0 ? p.confidence : 1e-12;
    v.wx += w * p.position.x();
    v.wy += w * p.position.y();
    v.wz += w * p.position.z();
    v.wr += w * p.r;
    v.wg += w * p.g;
    v.wb += w * p.b;
    v.w += w;
  }
  std::vector<MapPoint> out;
  out.reserve(order.size());
  for (int64_t key : order) {
    const Voxel& v = voxels[key];
    out.push_back({Eigen::Vector3f(v.wx / v.w, v.wy / v.w, v.wz / v.w), static_cast<uint8_t>(std::lround(v.wr / v.w)),
                   static_cast<uint8_t>(std::lround(v.wg / v.w)), static_cast<uint8_t>(std::lround(v.wb / v.w)),
                   static_cast<float>(v.w)});
  }
  return out;
}

std::vector<MapPoint> CropMap(const std::vector<MapPoint>& points, const Eigen::Vector3f& min,
                              const Eigen::Vector3f& max) {
  std::vector<MapPoint> out;
  for (const MapPoint& p : points) {
    if ((p.position.array() >= min.array()).all() && (p.position.array() <= max.array()).all()) out.push_back(p);
  }
  return out;
}

namespace {

// Mean distance of each point to its k nearest neighbours (PCL's statistic), tile by tile: each
// tile's kd-tree holds its own points and those within `margin` of it, so a point's neighbours
// closer than the margin are all found. Points with fewer than k neighbours get +inf.
std::vector<double> TiledMeanNeighbourDistance(const std::vector<MapPoint>& pts, int k, double tile, double margin,
                                               int threads) {
  struct Tile {
    std::vector<int> own, near;
  };
  std::map<std::pair<int64_t, int64_t>, Tile> tiles;
  for (int i = 0; i < static_cast<int>(pts.size()); ++i) {
    const double x = pts[i].position.x(), z = pts[i].position.z();
    const int64_t tx = static_cast<int64_t>(std::floor(x / tile)), tz = static_cast<int64_t>(std::floor(z / tile));
    tiles[{tx, tz}].own.push_back(i);
    const double fx = x - tx * tile, fz = z - tz * tile;
    const int lo_x = fx < margin ? -1 : 0, hi_x = fx > tile - margin ? 1 : 0;
    const int lo_z = fz < margin ? -1 : 0, hi_z = fz > tile - margin ? 1 : 0;
    for (int dx = lo_x; dx <= hi_x; ++dx)
      for (int dz = lo_z; dz <= hi_z; ++dz)
        if (dx || dz) tiles[{tx + dx, tz + dz}].near.push_back(i);
  }
  std::vector<const Tile*> list;
  for (const auto& kv : tiles)
    if (!kv.second.own.empty()) list.push_back(&kv.second);
  std::vector<double> mean(pts.size(), std::numeric_limits<double>::infinity());
  std::atomic<size_t> next{0};
  auto work = [&]() {
    std::vector<int> idx(k + 1);
    std::vector<float> sq(k + 1);
    for (size_t t; (t = next++) < list.size();) {
      const Tile& tl = *list[t];
      pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
      cloud->reserve(tl.own.size() + tl.near.size());
      for (const std::vector<int>* v : {&tl.own, &tl.near})
        for (int i : *v) cloud->push_back(pcl::PointXYZ(pts[i].position.x(), pts[i].position.y(), pts[i].position.z()));
      pcl::KdTreeFLANN<pcl::PointXYZ> tree;
      tree.setInputCloud(cloud);
      for (size_t j = 0; j < tl.own.size(); ++j) {
        if (tree.nearestKSearch((*cloud)[j], k + 1, idx, sq) < k + 1) continue;
        double sum = 0;
        for (int n = 1; n <= k; ++n) sum += std::sqrt(static_cast<double>(sq[n]));
        mean[tl.own[j]] = sum / k;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  return mean;
}

std::vector<MapPoint> TiledOutlierRemoval(std::vector<MapPoint> pts, const FusionOptions& o) {
  const std::vector<double> d =
      TiledMeanNeighbourDistance(pts, o.outlier_neighbours, o.outlier_tile_m, o.outlier_margin_m, o.threads);
  double sum = 0, sq = 0;
  size_t valid = 0;
  for (double v : d) {
    if (!std::isfinite(v)) continue;
    sum += v;
    sq += v * v;
    ++valid;
  }
  if (valid < 2) return {};
  const double mu = sum / valid;
  const double sd = std::sqrt(std::max(0.0, (sq - sum * sum / valid) / (valid - 1)));
  const double limit = mu + o.outlier_std * sd;
  std::vector<MapPoint> kept;
  kept.reserve(pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    if (d[i] <= limit) kept.push_back(pts[i]);
  return kept;
}

}  // namespace

std::vector<MapPoint> MapFuser::Finalize() {
  impl_->Flush(Eigen::Vector3d::Zero(), true);
  std::vector<MapPoint> pts = std::move(impl_->finished);
  impl_->finished.clear();
  if (impl_->o.outlier_neighbours <= 0 || pts.size() < static_cast<size_t>(impl_->o.outlier_neighbours) + 1) return pts;
  if (impl_->o.outlier_tile_m > 0) return TiledOutlierRemoval(std::move(pts), impl_->o);
  Cloud::Ptr cloud = ToCloud(pts);
  Cloud filtered;
  pcl::StatisticalOutlierRemoval<pcl_types::PointXYZRGBC> sor;
  sor.setInputCloud(cloud);
  sor.setMeanK(impl_->o.outlier_neighbours);
  sor.setStddevMulThresh(impl_->o.outlier_std);
  sor.filter(filtered);
  return FromCloud(filtered);
}

Status WritePly(const std::string& path, const std::vector<MapPoint>& points) {
  Cloud::Ptr c = ToCloud(points);
  return AtomicPcl(path, [&](const std::string& tmp) { return pcl::io::savePLYFileBinary(tmp, *c); });
}

Status WritePcd(const std::string& path, const std::vector<MapPoint>& points) {
  Cloud::Ptr c = ToCloud(points);
  return AtomicPcl(path, [&](const std::string& tmp) { return pcl::io::savePCDFileBinary(tmp, *c); });
}

Result<std::vector<MapPoint>> ReadPly(const std::string& path) {
  // PCL's reader warns about the `camera` element its own writer adds; failures come back here.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  if (!FileExists(path)) return NotFound(path + ": point cloud does not exist");
  Cloud c;
  if (pcl::io::loadPLYFile(path, c) != 0) return ParseError(path + ": cannot read PLY point cloud");
  return FromCloud(c);
}

Result<std::vector<MapPoint>> ReadPcd(const std::string& path) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  if (!FileExists(path)) return NotFound(path + ": point cloud does not exist");
  Cloud c;
  if (pcl::io::loadPCDFile(path, c) != 0) return ParseError(path + ": cannot read PCD point cloud");
  return FromCloud(c);
}

}  // namespace movedepth
