#include "movedepth/mapping/pose_graph.h"

#include <ceres/ceres.h>

#include <chrono>

namespace movedepth {
namespace {

// Residual of one relative-pose measurement: position of b seen from a, and twice the vector part
// of the rotation difference, both whitened by the measurement's sigmas.
struct RelativePoseError {
  RelativePoseError(const Pose3& a_from_b, double sigma_t, double sigma_r)
      : p_ab(a_from_b.translation()), q_ab(a_from_b.linear()), inv_t(1.0 / sigma_t), inv_r(1.0 / sigma_r) {}

  template <typename T>
  bool operator()(const T* pa, const T* qa, const T* pb, const T* qb, T* res) const {
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_a(pa), p_b(pb);
    Eigen::Map<const Eigen::Quaternion<T>> q_a(qa), q_b(qb);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Matrix<T, 3, 1> p_est = q_a_inv * (p_b - p_a);
    const Eigen::Quaternion<T> q_est = q_a_inv * q_b;
    const Eigen::Quaternion<T> dq = q_ab.template cast<T>() * q_est.conjugate();
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(res);
    r.template head<3>() = (p_est - p_ab.template cast<T>()) * T(inv_t);
    r.template tail<3>() = T(2.0) * dq.vec() * T(inv_r);
    return true;
  }

  Eigen::Vector3d p_ab;
  Eigen::Quaterniond q_ab;
  double inv_t, inv_r;
};

}  // namespace

Result<PoseGraphSummary> OptimizePoseGraph(std::vector<Pose3>& poses, const std::vector<PoseGraphEdge>& edges,
                                           const PoseGraphOptions& o) {
  const int n = static_cast<int>(poses.size());
  for (const PoseGraphEdge& e : edges) {
    if (e.a < 0 || e.b < 0 || e.a >= n || e.b >= n || e.a == e.b) {
      return InvalidArgument("pose graph edge (" + std::to_string(e.a) + ", " + std::to_string(e.b) +
                             ") names a missing frame (" + std::to_string(n) + " poses)");
    }
    if (!(e.sigma_translation_m > 0 && e.sigma_rotation_rad > 0)) {
      return InvalidArgument("pose graph edge (" + std::to_string(e.a) + ", " + std::to_string(e.b) + ") has a non-positive sigma");
    }
  }
  PoseGraphSummary out;
  if (n < 2 || edges.empty()) return out;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<Eigen::Vector3d> p(n);
  std::vector<Eigen::Quaterniond> q(n);
  for (int i = 0; i < n; ++i) {
    p[i] = poses[i].translation();
    q[i] = Eigen::Quaterniond(poses[i].linear()).normalized();
  }
  auto solve = [&](int lo, int hi) -> ceres::Solver::Summary {
    ceres::Problem problem;
    ceres::Manifold* manifold = new ceres::EigenQuaternionManifold;  // shared; the problem owns it
    bool manifold_used = false;
    for (const PoseGraphEdge& e : edges) {
      if (e.a < lo || e.b < lo || e.a >= hi || e.b >= hi) continue;
      auto* cost = new ceres::AutoDiffCostFunction<RelativePoseError, 6, 3, 4, 3, 4>(
          new RelativePoseError(e.a_from_b, e.sigma_translation_m, e.sigma_rotation_rad));
      problem.AddResidualBlock(cost, new ceres::HuberLoss(o.huber_delta), p[e.a].data(), q[e.a].coeffs().data(),
                               p[e.b].data(), q[e.b].coeffs().data());
    }
    for (int i = lo; i < hi; ++i) {
      if (problem.HasParameterBlock(q[i].coeffs().data())) {
        problem.SetManifold(q[i].coeffs().data(), manifold);
        manifold_used = true;
      }
    }
    // Gauge: the first pose of the window stays where it is.
    if (!manifold_used) delete manifold;
    if (problem.HasParameterBlock(p[lo].data())) {
      problem.SetParameterBlockConstant(p[lo].data());
      problem.SetParameterBlockConstant(q[lo].coeffs().data());
    }
    ceres::Solver::Options so;
    so.max_num_iterations = o.max_iterations;
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary s;
    ceres::Solve(so, &problem, &s);
    return s;
  };
  if (o.window > 1 && o.window < n) {
    // Sliding windows overlapping by half: each starts at a pose the previous window refined.
    const int step = std::max(1, o.window / 2);
    for (int lo = 0; lo < n - 1; lo += step) {
      const ceres::Solver::Summary s = solve(lo, std::min(n, lo + o.window));
      out.initial_cost += s.initial_cost;
      out.final_cost += s.final_cost;
      out.iterations += static_cast<int>(s.iterations.size());
      out.converged = s.termination_type == ceres::CONVERGENCE;
      if (lo + o.window >= n) break;
    }
    out.message = "sliding window";
  } else {
    const ceres::Solver::Summary s = solve(0, n);
    out.initial_cost = s.initial_cost;
    out.final_cost = s.final_cost;
    out.iterations = static_cast<int>(s.iterations.size());
    out.converged = s.termination_type == ceres::CONVERGENCE;
    out.message = s.BriefReport();
  }
  for (int i = 0; i < n; ++i) poses[i] = PoseFromTranslationQuaternion(p[i], q[i]);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace movedepth
