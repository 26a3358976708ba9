#include <pcl/point_types.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/registration/gicp.h>
#include <fstream>
#include <iostream>
#include <cmath>
using Cloud = pcl::PointCloud<pcl::PointXYZ>;
Cloud::Ptr Load(const std::string& f) {
  std::ifstream in(f, std::ios::binary); Cloud::Ptr c(new Cloud); float v[4];
  while (in.read(reinterpret_cast<char*>(v), 16)) { float r = std::sqrt(v[0]*v[0]+v[1]*v[1]+v[2]*v[2]); if (r > 3 && r < 60) c->push_back({v[0], v[1], v[2]}); }
  Cloud::Ptr d(new Cloud); pcl::VoxelGrid<pcl::PointXYZ> g; g.setInputCloud(c); g.setLeafSize(0.15f, 0.15f, 0.15f); g.filter(*d); return d;
}
int main(int argc, char** argv) {
  // icp DIR i j fwd_guess_m : prints velo_i_from_velo_j (row-major 3x4)
  std::string dir = argv[1]; int i = atoi(argv[2]), j = atoi(argv[3]); float fwd = atof(argv[4]);
  char a[512], b[512]; snprintf(a, 512, "%s/velodyne_points/data/%010d.bin", dir.c_str(), i); snprintf(b, 512, "%s/velodyne_points/data/%010d.bin", dir.c_str(), j);
  auto ti = Load(a), tj = Load(b);
  pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  icp.setInputSource(tj); icp.setInputTarget(ti); icp.setMaxCorrespondenceDistance(1.0); icp.setMaximumIterations(100); icp.setTransformationEpsilon(1e-9);
  Eigen::Matrix4f init = Eigen::Matrix4f::Identity(); init(0, 3) = fwd;
  Cloud out; icp.align(out, init);
  Eigen::Matrix4f T = icp.getFinalTransformation();
  icp.setMaxCorrespondenceDistance(0.3); icp.align(out, T); T = icp.getFinalTransformation();
  std::cout.precision(9);
  for (int r = 0; r < 3; ++r) for (int c = 0; c < 4; ++c) std::cout << T(r, c) << " ";
  std::cout << icp.getFitnessScore() << "\n";
}
