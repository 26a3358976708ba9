#include "bundle_adjustment.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <map>

namespace movedepth {
namespace {

// Pose blocks: q = world_from_cam rotation (Eigen order x y z w), c = camera centre in the world.
struct Reprojection {
  Reprojection(const BaCamera& k, const Eigen::Vector2d& px) : k(k), px(px) {}
  template <typename T>
  bool operator()(const T* q, const T* c, const T* x, T* r) const {
    const Eigen::Quaternion<T> wq(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 1> d(x[0] - c[0], x[1] - c[1], x[2] - c[2]);
    const Eigen::Matrix<T, 3, 1> p = wq.conjugate() * d;  // camera frame
    if (p(2) < T(1e-3)) return false;                      // behind the camera: reject the step
    r[0] = T(k.fx) * p(0) / p(2) + T(k.cx) - T(px.x());
    r[1] = T(k.fy) * p(1) / p(2) + T(k.cy) - T(px.y());
    return true;
  }
  BaCamera k;
  Eigen::Vector2d px;
};

struct StepLength {
  StepLength(double len, double sigma) : len(len), sigma(sigma) {}
  template <typename T>
  bool operator()(const T* ca, const T* cb, T* r) const {
    const T dx = cb[0] - ca[0], dy = cb[1] - ca[1], dz = cb[2] - ca[2];
    r[0] = (ceres::sqrt(dx * dx + dy * dy + dz * dz + T(1e-12)) - T(len)) / T(sigma);
    return true;
  }
  double len, sigma;
};

struct RelativePose {
  explicit RelativePose(const BaRelativePrior& p)
      : q_meas(p.a_from_b.linear()), t_meas(p.a_from_b.translation()), st(p.sigma_translation_m),
        sr(p.sigma_rotation_rad) {}
  template <typename T>
  bool operator()(const T* qa, const T* ca, const T* qb, const T* cb, T* r) const {
    const Eigen::Quaternion<T> a(qa[3], qa[0], qa[1], qa[2]), b(qb[3], qb[0], qb[1], qb[2]);
    const Eigen::Quaternion<T> rel = a.conjugate() * b;
    const Eigen::Quaternion<T> err = q_meas.cast<T>().conjugate() * rel;
    T e[4] = {err.w(), err.x(), err.y(), err.z()}, aa[3];
    ceres::QuaternionToAngleAxis(e, aa);
    const Eigen::Matrix<T, 3, 1> d(cb[0] - ca[0], cb[1] - ca[1], cb[2] - ca[2]);
    const Eigen::Matrix<T, 3, 1> t = a.conjugate() * d;
    for (int i = 0; i < 3; ++i) {
      r[i] = aa[i] / T(sr);
      r[3 + i] = (t(i) - T(t_meas(i))) / T(st);
    }
    return true;
  }
  Eigen::Quaterniond q_meas;
  Eigen::Vector3d t_meas;
  double st, sr;
};

bool Project(const BaCamera& k, const Pose3& world_from_cam, const Eigen::Vector3d& x, Eigen::Vector2d* px) {
  const Eigen::Vector3d p = world_from_cam.linear().transpose() * (x - world_from_cam.translation());
  if (p.z() < 1e-3) return false;
  *px = Eigen::Vector2d(k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy);
  return true;
}

double Rms(const BundleAdjustmentProblem& p) {
  double sum = 0;
  for (const BaObservation& o : p.observations) {
    Eigen::Vector2d px;
    sum += Project(p.camera, p.world_from_cam[o.frame], p.points[o.point], &px) ? (px - o.px).squaredNorm() : 1e4;
  }
  return p.observations.empty() ? 0.0 : std::sqrt(sum / p.observations.size());
}

}  // namespace

bool TriangulatePoint(const BaCamera& k, const std::vector<Pose3>& world_from_cam,
                      const std::vector<BaObservation>& obs, double min_depth_m, double max_error_px,
                      Eigen::Vector3d* point) {
  if (obs.size() < 2) return false;
  Eigen::MatrixXd a(2 * obs.size(), 4);
  double max_angle = 0;
  std::vector<Eigen::Vector3d> rays;
  for (size_t i = 0; i < obs.size(); ++i) {
    const Pose3& w = world_from_cam[obs[i].frame];
    const Eigen::Matrix3d r = w.linear().transpose();
    Eigen::Matrix<double, 3, 4> p;
    p << r, -r * w.translation();
    const double x = (obs[i].px.x() - k.cx) / k.fx, y = (obs[i].px.y() - k.cy) / k.fy;
    a.row(2 * i) = x * p.row(2) - p.row(0);
    a.row(2 * i + 1) = y * p.row(2) - p.row(1);
    rays.push_back((w.linear() * Eigen::Vector3d(x, y, 1)).normalized());
  }
  for (size_t i = 0; i < rays.size(); ++i) {
    for (size_t j = i + 1; j < rays.size(); ++j) {
      max_angle = std::max(max_angle, std::acos(std::clamp(rays[i].dot(rays[j]), -1.0, 1.0)));
    }
  }
  if (max_angle < 0.05 * M_PI / 180) return false;  // depth undetermined
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (std::abs(h(3)) < 1e-12) return false;
  const Eigen::Vector3d x = h.head<3>() / h(3);
  for (const BaObservation& o : obs) {
    const Pose3& w = world_from_cam[o.frame];
    const double depth = (w.linear().transpose() * (x - w.translation())).z();
    Eigen::Vector2d px;
    if (depth < min_depth_m || !Project(k, w, x, &px) || (px - o.px).norm() > max_error_px) return false;
  }
  *point = x;
  return true;
}

Result<BundleAdjustmentSummary> SolveBundleAdjustment(const BundleAdjustmentOptions& o,
                                                      BundleAdjustmentProblem* p) {
  const int n = static_cast<int>(p->world_from_cam.size());
  if (!p->fixed.empty() && static_cast<int>(p->fixed.size()) != n) return InvalidArgument("bundle adjustment: fixed has the wrong size");
  if (!p->shares_pose_with.empty() && static_cast<int>(p->shares_pose_with.size()) != n) {
    return InvalidArgument("bundle adjustment: shares_pose_with has the wrong size");
  }
  // Owner of each frame's pose block (a stop shares its predecessor's).
  std::vector<int> owner(n);
  for (int i = 0; i < n; ++i) {
    const int s = p->shares_pose_with.empty() ? -1 : p->shares_pose_with[i];
    if (s >= i) return InvalidArgument("bundle adjustment: frame " + std::to_string(i) + " shares a later pose");
    owner[i] = s < 0 ? i : owner[s];
  }
  for (int i = 0; i < n; ++i) {
    if (!p->world_from_cam[i].matrix().allFinite()) {
      return InvalidArgument("bundle adjustment: frame " + std::to_string(i) + " has a non-finite pose");
    }
  }
  for (const Eigen::Vector3d& x : p->points) {
    if (!x.allFinite()) return InvalidArgument("bundle adjustment: a point is not finite");
  }
  std::vector<std::array<double, 4>> q(n);
  std::vector<std::array<double, 3>> c(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Quaterniond r(p->world_from_cam[i].linear());
    q[i] = {r.x(), r.y(), r.z(), r.w()};
    const Eigen::Vector3d t = p->world_from_cam[i].translation();
    c[i] = {t.x(), t.y(), t.z()};
  }
  std::vector<std::array<double, 3>> x(p->points.size());
  for (size_t i = 0; i < p->points.size(); ++i) x[i] = {p->points[i].x(), p->points[i].y(), p->points[i].z()};

  ceres::Problem problem;
  for (const BaObservation& ob : p->observations) {
    if (ob.frame < 0 || ob.frame >= n || ob.point < 0 || ob.point >= static_cast<int>(x.size())) {
      return InvalidArgument("bundle adjustment: observation of an unknown frame or point");
    }
    const int f = owner[ob.frame];
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Reprojection, 2, 4, 3, 3>(new Reprojection(p->camera, ob.px)),
                             new ceres::HuberLoss(o.huber_px), q[f].data(), c[f].data(), x[ob.point].data());
  }
  for (const BaStepPrior& s : p->steps) {
    const int a = owner[s.a], b = owner[s.b];
    if (a == b || !(s.sigma_m > 0)) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StepLength, 1, 3, 3>(new StepLength(s.length_m, s.sigma_m)),
                             nullptr, c[a].data(), c[b].data());
  }
  for (const BaRelativePrior& r : p->relatives) {
    const int a = owner[r.a], b = owner[r.b];
    if (a == b) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RelativePose, 6, 4, 3, 4, 3>(new RelativePose(r)),
                             new ceres::HuberLoss(3.0), q[a].data(), c[a].data(), q[b].data(), c[b].data());
  }
  int free_poses = 0;
  for (int i = 0; i < n; ++i) {
    if (owner[i] != i || !problem.HasParameterBlock(q[i].data())) continue;
    problem.SetManifold(q[i].data(), new ceres::EigenQuaternionManifold);
    if (!p->fixed.empty() && p->fixed[i]) {
      problem.SetParameterBlockConstant(q[i].data());
      problem.SetParameterBlockConstant(c[i].data());
    } else {
      ++free_poses;
    }
  }
  if (free_poses == 0) return InvalidArgument("bundle adjustment: no free pose");
  BundleAdjustmentSummary out;
  out.initial_rms_px = Rms(*p);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = o.threads;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.iterations = static_cast<int>(summary.iterations.size());
  out.usable = summary.IsSolutionUsable();
  for (int i = 0; i < n && out.usable; ++i) {
    out.usable = std::isfinite(q[i][0] + q[i][1] + q[i][2] + q[i][3] + c[i][0] + c[i][1] + c[i][2]);
  }
  for (size_t i = 0; i < x.size() && out.usable; ++i) out.usable = std::isfinite(x[i][0] + x[i][1] + x[i][2]);
  if (!out.usable) return out;
  for (int i = 0; i < n; ++i) {
    const int f = owner[i];
    p->world_from_cam[i].linear() = Eigen::Quaterniond(q[f][3], q[f][0], q[f][1], q[f][2]).normalized().toRotationMatrix();
    p->world_from_cam[i].translation() = Eigen::Vector3d(c[f][0], c[f][1], c[f][2]);
  }
  for (size_t i = 0; i < x.size(); ++i) p->points[i] = Eigen::Vector3d(x[i][0], x[i][1], x[i][2]);
  out.final_rms_px = Rms(*p);
  for (const BaObservation& ob : p->observations) {
    Eigen::Vector2d px;
    out.observations_within_huber += Project(p->camera, p->world_from_cam[ob.frame], p->points[ob.point], &px) &&
                                     (px - ob.px).norm() <= o.huber_px;
  }
  return out;
}

}  // namespace movedepth
