#include "movedepth/mapping/map_metrics.h"

#include <flann/flann.hpp>

#include <algorithm>
#include <cmath>

namespace movedepth {
namespace {

// Distance from every query point to its nearest point of `cloud` (one FLANN kd-tree, queried in
// blocks, single-threaded).
std::vector<float> NearestDistances(const std::vector<Eigen::Vector3f>& cloud, const std::vector<Eigen::Vector3f>& query) {
  std::vector<float> xyz;
  xyz.reserve(3 * cloud.size());
  for (const Eigen::Vector3f& p : cloud) xyz.insert(xyz.end(), p.data(), p.data() + 3);
  flann::Index<flann::L2_Simple<float>> index(flann::Matrix<float>(xyz.data(), cloud.size(), 3),
                                              flann::KDTreeSingleIndexParams(15));
  index.buildIndex();
  flann::SearchParams params(-1, 0.0f, true);
  params.cores = 1;
  std::vector<float> q, out(query.size());
  constexpr size_t kBlock = 1 << 15;
  std::vector<int> idx(kBlock);
  std::vector<float> sq(kBlock);
  for (size_t first = 0; first < query.size(); first += kBlock) {
    const size_t m = std::min(kBlock, query.size() - first);
    q.clear();
    for (size_t j = 0; j < m; ++j) q.insert(q.end(), query[first + j].data(), query[first + j].data() + 3);
    flann::Matrix<int> im(idx.data(), m, 1);
    flann::Matrix<float> dm(sq.data(), m, 1);
    index.knnSearch(flann::Matrix<float>(q.data(), m, 3), im, dm, 1, params);
    for (size_t j = 0; j < m; ++j) out[first + j] = std::sqrt(sq[j]);
  }
  return out;
}

}  // namespace

Result<MapAccuracy> ComputeMapAccuracy(const std::vector<Eigen::Vector3f>& map_in,
                                       const std::vector<Eigen::Vector3f>& reference, const MapAccuracyOptions& o) {
  if (map_in.empty()) return InvalidArgument("map accuracy: the map has no points");
  if (reference.empty()) return InvalidArgument("map accuracy: no reference points");
  for (double t : o.thresholds_m) {
    if (!(t > 0)) return InvalidArgument("map accuracy: thresholds must be > 0");
  }
  std::vector<Eigen::Vector3f> map;
  const size_t step = o.max_map_points > 0 ? std::max<size_t>(1, (map_in.size() + o.max_map_points - 1) / o.max_map_points) : 1;
  for (size_t i = 0; i < map_in.size(); i += step) map.push_back(map_in[i]);
  MapAccuracy a;
  a.map_points = map.size();
  a.reference_points = reference.size();
  a.thresholds_m = o.thresholds_m;
  std::vector<float> to_ref = NearestDistances(reference, map);
  const std::vector<float> to_map = NearestDistances(map, reference);
  double sum = 0;
  for (float d : to_ref) sum += d;
  a.mean_m = sum / to_ref.size();
  for (double t : o.thresholds_m) {
    a.precision.push_back(static_cast<double>(std::count_if(to_ref.begin(), to_ref.end(), [t](float d) { return d <= t; })) /
                          to_ref.size());
    a.completeness.push_back(
        static_cast<double>(std::count_if(to_map.begin(), to_map.end(), [t](float d) { return d <= t; })) / to_map.size());
  }
  std::nth_element(to_ref.begin(), to_ref.begin() + to_ref.size() / 2, to_ref.end());
  a.median_m = to_ref[to_ref.size() / 2];
  return a;
}

}  // namespace movedepth
