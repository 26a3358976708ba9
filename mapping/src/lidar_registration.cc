#include "movedepth/mapping/lidar_registration.h"

#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>

#include <cmath>
#include <string>

namespace movedepth {
namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

Cloud::Ptr Thinned(const std::vector<Eigen::Vector3f>& pts, const ScanRegistrationOptions& o) {
  Cloud::Ptr in(new Cloud), out(new Cloud);
  in->reserve(pts.size());
  for (const Eigen::Vector3f& p : pts) {
    const double r = p.norm();
    if (std::isfinite(r) && r >= o.min_range_m && r <= o.max_range_m)
      in->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  }
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(in);
  const float leaf = static_cast<float>(o.voxel_m);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.filter(*out);
  return out;
}

}  // namespace

Result<ScanRegistration> RegisterScans(const std::vector<Eigen::Vector3f>& a,
                                       const std::vector<Eigen::Vector3f>& b,
                                       const Pose3& initial_a_from_b,
                                       const ScanRegistrationOptions& o) {
  if (!(o.voxel_m > 0) || !(o.max_range_m > o.min_range_m) || o.stage_distances_m.empty() ||
      o.max_iterations < 1) {
    return InvalidArgument(
        "scan registration: voxel_m > 0, max_range_m > min_range_m, at least one stage and "
        "max_iterations >= 1 are needed");
  }
  const Cloud::Ptr ca = Thinned(a, o), cb = Thinned(b, o);
  constexpr size_t kMinPoints = 100;
  for (const auto& [name, c] : {std::pair{"first", ca}, std::pair{"second", cb}}) {
    if (c->size() < kMinPoints) {
      return InvalidArgument(std::string("scan registration: the ") + name + " scan has " +
                             std::to_string(c->size()) + " points left within " +
                             std::to_string(o.min_range_m) + ".." + std::to_string(o.max_range_m) +
                             " m after thinning (at least 100 needed)");
    }
  }
  Eigen::Matrix4f guess = initial_a_from_b.matrix().cast<float>();
  ScanRegistration r;
  bool optimiser_ok = true;
  Eigen::Matrix4f before_last = guess;
  Cloud moved;
  for (double d : o.stage_distances_m) {
    before_last = guess;
    pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
    icp.setInputSource(cb);
    icp.setInputTarget(ca);
    icp.setMaxCorrespondenceDistance(d);
    icp.setMaximumIterations(o.max_iterations);
    icp.setTransformationEpsilon(1e-10);
    icp.setRotationEpsilon(1e-10);
    icp.setMaximumOptimizerIterations(100);
    icp.align(moved, guess);
    // PCL's GICP also reports convergence when it runs out of iterations: only a failure counts.
    optimiser_ok = optimiser_ok && icp.hasConverged();
    guess = icp.getFinalTransformation();
  }
  // Settled: the finest stage moved the pose by less than 2 cm and 0.02 deg.
  const Eigen::Matrix4d last_step = (before_last.inverse() * guess).cast<double>();
  const double step_deg =
      Eigen::AngleAxisd(Eigen::Matrix3d(last_step.topLeftCorner<3, 3>())).angle() * 180 / M_PI;
  r.converged = optimiser_ok && last_step.topRightCorner<3, 1>().norm() < 0.02 && step_deg < 0.02;
  Eigen::Matrix4d m = guess.cast<double>();
  r.a_from_b = Pose3(m);
  r.a_from_b.linear() = Eigen::Quaterniond(m.topLeftCorner<3, 3>()).normalized().toRotationMatrix();
  // Inliers: b's points within inlier_distance_m of a after the final transform.
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(ca);
  std::vector<int> index(1);
  std::vector<float> d2(1);
  size_t inliers = 0;
  double sum = 0;
  const double max2 = o.inlier_distance_m * o.inlier_distance_m;
  for (const pcl::PointXYZ& p : cb->points) {
    const Eigen::Vector3d q = r.a_from_b * Eigen::Vector3d(p.x, p.y, p.z);
    if (tree.nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), 1, index, d2) < 1 || d2[0] > max2) {
      continue;
    }
    ++inliers;
    sum += d2[0];
  }
  r.inlier_fraction = static_cast<double>(inliers) / cb->size();
  r.inlier_rms_m = inliers ? std::sqrt(sum / inliers) : 0.0;
  r.points_a = static_cast<int>(ca->size());
  r.points_b = static_cast<int>(cb->size());
  return r;
}

}  // namespace movedepth
