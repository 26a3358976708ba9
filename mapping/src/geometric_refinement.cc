#include "movedepth/mapping/geometric_refinement.h"

#include <algorithm>
#include <map>
#include <unordered_map>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <ceres/sphere_manifold.h>

#include "bundle_adjustment.h"

namespace movedepth {
namespace {

// The median (the upper one of an even count) of a non-empty list.
double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// A pair posed by a pure-rotation fit because it had no parallax (not for too few inliers).
bool WithoutParallax(const GeometricFrameInfo& fi) {
  return fi.source == PoseSource::kGeometryRotation && fi.no_parallax;
}

// Angle between two unit vectors, degrees.
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180 / M_PI;
}

// Sampson distance of a correspondence (normalised coordinates) under E = [t]x R, for
// x_cur = R x_prev + t; scaled by the focal length so that it reads in pixels.
struct SampsonError {
  SampsonError(const Eigen::Vector2d& prev, const Eigen::Vector2d& cur, double focal)
      : x1(prev), x2(cur), f(focal) {}
  template <typename T>
  bool operator()(const T* q, const T* t, T* residual) const {  // q: Eigen order x y z w
    const Eigen::Quaternion<T> rq(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 3> R = rq.toRotationMatrix();
    Eigen::Matrix<T, 3, 3> tx;
    tx << T(0), -t[2], t[1], t[2], T(0), -t[0], -t[1], t[0], T(0);
    const Eigen::Matrix<T, 3, 3> E = tx * R;
    const Eigen::Matrix<T, 3, 1> a(T(x1.x()), T(x1.y()), T(1)), b(T(x2.x()), T(x2.y()), T(1));
    const Eigen::Matrix<T, 3, 1> Ea = E * a, Etb = E.transpose() * b;
    const T e = b.dot(Ea);
    const T d = Ea(0) * Ea(0) + Ea(1) * Ea(1) + Etb(0) * Etb(0) + Etb(1) * Etb(1) + T(1e-18);
    residual[0] = T(f) * e / ceres::sqrt(d);
    return true;
  }
  Eigen::Vector2d x1, x2;
  double f;
};

// Refines (R, unit t) of x_cur = R x_prev + t on the inliers: Sampson error, Huber loss (pixels).
void RefineTwoView(const std::vector<Eigen::Vector2d>& prev, const std::vector<Eigen::Vector2d>& cur, double focal,
                   double huber_px, Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  Eigen::Quaterniond q(*R);
  double qd[4] = {q.x(), q.y(), q.z(), q.w()};
  double td[3] = {t->x(), t->y(), t->z()};
  ceres::Problem problem;
  for (size_t i = 0; i < prev.size(); ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SampsonError, 1, 4, 3>(new SampsonError(prev[i], cur[i], focal)),
                             new ceres::HuberLoss(huber_px), qd, td);
  }
  problem.SetManifold(qd, new ceres::EigenQuaternionManifold);
  problem.SetManifold(td, new ceres::SphereManifold<3>);
  ceres::Solver::Options opts;
  opts.max_num_iterations = 20;
  opts.linear_solver_type = ceres::DENSE_QR;
  opts.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(opts, &problem, &summary);
  if (!summary.IsSolutionUsable()) return;
  *R = Eigen::Quaterniond(qd[3], qd[0], qd[1], qd[2]).normalized().toRotationMatrix();
  *t = Eigen::Vector3d(td[0], td[1], td[2]).normalized();
}

// Pixel error of a pure-rotation homography x_cur ~ K R K^-1 x_prev (no baseline).
struct RotationOnlyError {
  RotationOnlyError(const Eigen::Vector2d& prev, const Eigen::Vector2d& cur, const Eigen::Matrix3d& K)
      : x1(prev), x2(cur), k(K) {}
  template <typename T>
  bool operator()(const T* q, T* residual) const {
    const Eigen::Quaternion<T> rq(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 1> ray((T(x1.x()) - T(k(0, 2))) / T(k(0, 0)), (T(x1.y()) - T(k(1, 2))) / T(k(1, 1)), T(1));
    const Eigen::Matrix<T, 3, 1> r = rq.toRotationMatrix() * ray;
    residual[0] = T(k(0, 0)) * r(0) / r(2) + T(k(0, 2)) - T(x2.x());
    residual[1] = T(k(1, 1)) * r(1) / r(2) + T(k(1, 2)) - T(x2.y());
    return true;
  }
  Eigen::Vector2d x1, x2;
  Eigen::Matrix3d k;
};

// cur_from_prev rotation of a pair without baseline; returns the inlier count (residual within
// `inlier_px`) and writes *R.
int FitRotationOnly(const std::vector<cv::Point2f>& p0, const std::vector<cv::Point2f>& p1, const Eigen::Matrix3d& K,
                    double inlier_px, Eigen::Matrix3d* R) {
  Eigen::Quaterniond q(*R);
  double qd[4] = {q.x(), q.y(), q.z(), q.w()};
  ceres::Problem problem;
  for (size_t i = 0; i < p0.size(); ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RotationOnlyError, 2, 4>(new RotationOnlyError(
                                 Eigen::Vector2d(p0[i].x, p0[i].y), Eigen::Vector2d(p1[i].x, p1[i].y), K)),
                             new ceres::CauchyLoss(inlier_px), qd);
  }
  problem.SetManifold(qd, new ceres::EigenQuaternionManifold);
  ceres::Solver::Options opts;
  opts.max_num_iterations = 20;
  opts.linear_solver_type = ceres::DENSE_QR;
  ceres::Solver::Summary summary;
  ceres::Solve(opts, &problem, &summary);
  if (!summary.IsSolutionUsable()) return 0;
  *R = Eigen::Quaterniond(qd[3], qd[0], qd[1], qd[2]).normalized().toRotationMatrix();
  int inliers = 0;
  const Eigen::Matrix3d H = K * *R * K.inverse();
  for (size_t i = 0; i < p0.size(); ++i) {
    const Eigen::Vector3d x = H * Eigen::Vector3d(p0[i].x, p0[i].y, 1.0);
    inliers += std::hypot(x.x() / x.z() - p1[i].x, x.y() / x.z() - p1[i].y) < inlier_px;
  }
  return inliers;
}

}  // namespace

const char* PoseSourceName(PoseSource s) {
  switch (s) {
    case PoseSource::kNetwork: return "network";
    case PoseSource::kGeometry: return "geometry";
    case PoseSource::kGeometryRotation: return "geometry_rotation";
    case PoseSource::kStatic: return "static";
  }
  return "?";
}

Status GeometricRefinementOptions::Validate(const std::string& ctx) const {
  if (max_features < 8) return InvalidArgument(ctx + ".max_features must be >= 8");
  if (grid_cols < 1 || grid_rows < 1) return InvalidArgument(ctx + ".grid_cols and grid_rows must be >= 1");
  if (!(min_corner_distance_px > 0) || !(corner_quality > 0 && corner_quality < 1)) {
    return InvalidArgument(ctx + ": min_corner_distance_px must be > 0 and corner_quality in (0, 1)");
  }
  if (klt_window_px < 5 || klt_levels < 0) return InvalidArgument(ctx + ": klt_window_px >= 5, klt_levels >= 0");
  if (!(fb_max_error_px > 0) || !(ransac_threshold_px > 0)) {
    return InvalidArgument(ctx + ": fb_max_error_px and ransac_threshold_px must be > 0");
  }
  if (min_inliers < 8) return InvalidArgument(ctx + ".min_inliers must be >= 8 (the 5-point solver needs spare points)");
  if (continuity_frames < 1) return InvalidArgument(ctx + ".continuity_frames must be >= 1");
  if (!(min_parallax_px >= 0) || !(max_rotation_gap_deg > 0) || !(max_direction_gap_deg > 0)) {
    return InvalidArgument(ctx + ": min_parallax_px >= 0, max_rotation_gap_deg and max_direction_gap_deg > 0");
  }
  if (!(step_min_parallax_px >= 0) || !(step_max_depth_m > 1) || step_min_points < 1 || step_window < 0 ||
      !(step_disagreement >= 0 && step_disagreement < 1)) {
    return InvalidArgument(ctx + ": step_min_parallax_px >= 0, step_max_depth_m > 1 (metres), step_min_points >= 1, "
                           "step_window >= 0, step_disagreement in [0, 1)");
  }
  if (!(sigma_rotation_rad > 0)) return InvalidArgument(ctx + ".sigma_rotation_rad must be > 0");
  if (!(image_scale > 0.1 && image_scale <= 1)) return InvalidArgument(ctx + ".image_scale must be in (0.1, 1]");
  if (ba_window != 0 && ba_window < 3) return InvalidArgument(ctx + ".ba_window must be 0 (off) or >= 3");
  if (ba_stride < 1 || (ba_window > 0 && ba_stride >= ba_window)) {
    return InvalidArgument(ctx + ".ba_stride must be in [1, ba_window) so that windows overlap");
  }
  if (ba_min_track_length < 2) return InvalidArgument(ctx + ".ba_min_track_length must be >= 2");
  if (!(ba_huber_px > 0) || !(ba_step_sigma > 0) || !(ba_max_correction_deg > 0) || !(ba_max_rms_px > 0)) {
    return InvalidArgument(ctx + ": ba_huber_px, ba_step_sigma, ba_max_correction_deg and ba_max_rms_px must be > 0");
  }
  if (ba_max_iterations < 1) return InvalidArgument(ctx + ".ba_max_iterations must be >= 1");
  return Status::Ok();
}

struct GeometricRefinement::Impl {
  GeometricRefinementOptions o;
  cv::Mat prev_gray, prev_mask, cur_mask;
  std::vector<GeometricFrameInfo> info;
  std::vector<Pose3> geo_prev_from_cur;  // rotation + unit direction (geometry frames only)
  std::vector<double> depth_step_m;      // the pair's step from the depth, metres (0: none)
  std::vector<double> step_factor;       // what Refine scaled each step by (0: left alone)
  // The unit direction (prev_from_cur) of the last pair whose pose the geometry gave, and its frame.
  Eigen::Vector3d last_direction = Eigen::Vector3d::Zero();
  int last_direction_frame = -1;
  double seconds = 0, ba_seconds = 0;
  int ba_windows = 0;
  // Tracks alive in the previous frame (tracking resolution) and their ids.
  std::vector<cv::Point2f> carried;
  std::vector<int> carried_ids;
  int next_id = 0;
  // Observations per frame, for the bundle adjustment: track id and pixel (tracking resolution).
  struct TrackObs {
    int id;
    Eigen::Vector2d px;
  };
  std::vector<std::vector<TrackObs>> obs;
  std::unordered_map<int, int> last_obs_frame;
  BaCamera camera;

  // One pair's tracks: prev pixels, cur pixels, ids, and whether the geometry kept each one.
  struct PairTracks {
    std::vector<cv::Point2f> p0, p1;
    std::vector<int> ids;
    std::vector<uchar> keep;
  };

  std::vector<cv::Point2f> Detect(const cv::Mat& gray) const {
    std::vector<cv::Point2f> all;
    const int per = std::max(1, o.max_features / (o.grid_cols * o.grid_rows));
    for (int r = 0; r < o.grid_rows; ++r) {
      for (int c = 0; c < o.grid_cols; ++c) {
        const cv::Rect cell(c * gray.cols / o.grid_cols, r * gray.rows / o.grid_rows, gray.cols / o.grid_cols,
                            gray.rows / o.grid_rows);
        std::vector<cv::Point2f> pts;
        if (prev_mask.empty()) {
          cv::goodFeaturesToTrack(gray(cell), pts, per, o.corner_quality, o.min_corner_distance_px);
        } else {
          cv::goodFeaturesToTrack(gray(cell), pts, per, o.corner_quality, o.min_corner_distance_px, prev_mask(cell));
        }
        for (const auto& p : pts) all.emplace_back(p.x + cell.x, p.y + cell.y);
      }
    }
    return all;
  }

  // Ids for fresh corners: a corner within 1 px of where a live track arrived continues it (each
  // track at most once); the others start new tracks.
  std::vector<int> LinkToTracks(const std::vector<cv::Point2f>& corners) {
    const float link2 = 1.0f;  // (1 px)^2
    const int cell = 4;
    std::unordered_multimap<long long, int> grid;
    auto key = [](int gx, int gy) { return static_cast<long long>(gx) * 1000003LL + gy; };
    for (size_t j = 0; j < carried.size(); ++j) {
      grid.emplace(key(static_cast<int>(carried[j].x) / cell, static_cast<int>(carried[j].y) / cell), static_cast<int>(j));
    }
    std::vector<char> taken(carried.size(), 0);
    std::vector<int> ids(corners.size(), -1);
    for (size_t i = 0; i < corners.size(); ++i) {
      const cv::Point2f& c = corners[i];
      const int gx = static_cast<int>(c.x) / cell, gy = static_cast<int>(c.y) / cell;
      int best = -1;
      float best_d = link2;
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          auto range = grid.equal_range(key(gx + dx, gy + dy));
          for (auto it = range.first; it != range.second; ++it) {
            const cv::Point2f d = carried[it->second] - c;
            const float d2 = d.x * d.x + d.y * d.y;
            if (!taken[it->second] && d2 <= best_d) best_d = d2, best = it->second;
          }
        }
      }
      if (best >= 0) taken[best] = 1;
      ids[i] = best >= 0 ? carried_ids[best] : next_id++;
    }
    return ids;
  }

  // Tracks prev -> cur with the forward-backward check; keeps the matched pairs (and their ids).
  void Track(const cv::Mat& cur, PairTracks* t) const {
    std::vector<cv::Point2f> fwd, back;
    std::vector<uchar> st1, st2;
    std::vector<float> err;
    const cv::Size win(o.klt_window_px, o.klt_window_px);
    cv::calcOpticalFlowPyrLK(prev_gray, cur, t->p0, fwd, st1, err, win, o.klt_levels);
    cv::calcOpticalFlowPyrLK(cur, prev_gray, fwd, back, st2, err, win, o.klt_levels);
    PairTracks out;
    for (size_t i = 0; i < t->p0.size(); ++i) {
      if (!st1[i] || !st2[i]) continue;
      const cv::Point2f d = back[i] - t->p0[i];
      if (d.x * d.x + d.y * d.y > o.fb_max_error_px * o.fb_max_error_px) continue;
      if (fwd[i].x < 0 || fwd[i].y < 0 || fwd[i].x > cur.cols - 1 || fwd[i].y > cur.rows - 1) continue;
      if (!cur_mask.empty() && !cur_mask.at<uchar>(cvRound(fwd[i].y), cvRound(fwd[i].x))) continue;
      out.p0.push_back(t->p0[i]);
      out.p1.push_back(fwd[i]);
      out.ids.push_back(t->ids[i]);
    }
    out.keep.assign(out.p0.size(), 1);
    *t = std::move(out);
  }

  // One bundle-adjustment window [start, end] over track->world_from_cam (see the header, step 6).
  void AdjustWindow(int start, int end, const std::vector<PoseGraphEdge*>& consecutive, OdometryTrack* track) {
    const int w = end - start + 1;
    // Frames no window has adjusted yet start from their edge, chained on the (adjusted) frame
    // before them.
    for (int f = start + 1; f <= end; ++f) {
      if (!info[f].bundle_adjusted) track->world_from_cam[f] = track->world_from_cam[f - 1] * consecutive[f]->a_from_b;
    }
    BundleAdjustmentProblem p;
    p.camera = camera;
    p.world_from_cam.assign(track->world_from_cam.begin() + start, track->world_from_cam.begin() + end + 1);
    p.fixed.assign(w, false);
    p.fixed[0] = true;
    p.shares_pose_with.assign(w, -1);
    std::map<int, std::vector<BaObservation>> by_id;
    for (int i = 0; i < w; ++i) {
      const int f = start + i;
      if (i > 0 && track->frames[f].is_static) {
        p.shares_pose_with[i] = i - 1;
        continue;  // a stop adds no view
      }
      for (const TrackObs& t : obs[f]) by_id[t.id].push_back({i, 0, t.px});
    }
    for (auto& [id, list] : by_id) {
      if (static_cast<int>(list.size()) < o.ba_min_track_length) continue;
      Eigen::Vector3d x;
      if (!TriangulatePoint(p.camera, p.world_from_cam, list, 0.5, 2 * o.ba_max_rms_px, &x)) continue;
      for (BaObservation& ob : list) ob.point = static_cast<int>(p.points.size());
      p.points.push_back(x);
      p.observations.insert(p.observations.end(), list.begin(), list.end());
    }
    auto note = [&](const std::string& why) {
      info[end].bundle_adjustment_note = "bundle adjustment of frames " + std::to_string(start) + "-" +
                                         std::to_string(end) + " not used: " + why;
    };
    if (p.points.size() < 20) return note(std::to_string(p.points.size()) + " triangulated tracks");
    for (int i = 1; i < w; ++i) {
      const int f = start + i;
      if (track->frames[f].is_static) continue;
      const PoseGraphEdge& e = *consecutive[f];
      const double len = e.a_from_b.translation().norm();
      if (len > 1e-6) p.steps.push_back({i - 1, i, len, o.ba_step_sigma * len + 0.005});
      if (info[f].source != PoseSource::kGeometry) {
        p.relatives.push_back({i - 1, i, e.a_from_b, e.sigma_translation_m, e.sigma_rotation_rad});
      }
    }
    BundleAdjustmentOptions bo;
    bo.huber_px = o.ba_huber_px;
    bo.max_iterations = o.ba_max_iterations;
    const std::vector<Pose3> before = p.world_from_cam;
    Result<BundleAdjustmentSummary> r = SolveBundleAdjustment(bo, &p);
    if (!r.ok()) return note(r.status().message());
    if (!r->usable) return note("the solver found no usable solution");
    if (!(r->final_rms_px <= o.ba_max_rms_px)) return note("reprojection RMS " + std::to_string(r->final_rms_px) + " px");
    for (int i = 1; i < w; ++i) {
      const Pose3 a = before[i - 1].inverse() * before[i], b = p.world_from_cam[i - 1].inverse() * p.world_from_cam[i];
      const double turn = RotationAngleRad(Pose3(a.linear().transpose() * b.linear())) * 180 / M_PI;
      if (!(turn <= o.ba_max_correction_deg)) return note("it turned frame " + std::to_string(start + i) + " by " + std::to_string(turn) + " deg");
    }
    for (int i = 1; i < w; ++i) {
      track->world_from_cam[start + i] = p.world_from_cam[i];
      info[start + i].bundle_adjusted = true;
      info[start + i].bundle_adjustment_note.clear();
    }
    ++ba_windows;
  }

  // step_from_depth: the step (metres) at which the pair's inlier tracks, triangulated with the
  // geometric pose (prev_from_cur, unit translation), lie at the written depth of the current
  // frame (depth_units x metres_per_unit, any resolution); 0 with too few usable tracks.
  double StepFromDepth(const PairTracks& pt, const Intrinsics& k, const Pose3& prev_from_cur, const cv::Mat& depth_units,
                       double metres_per_unit, const cv::Size& image, double min_parallax_px) const {
    const Eigen::Matrix3d K = k.K(), Kinv = K.inverse();
    const Eigen::Matrix3d& R = prev_from_cur.linear();
    const Eigen::Vector3d& t = prev_from_cur.translation();
    const double sx = static_cast<double>(depth_units.cols) / image.width;
    const double sy = static_cast<double>(depth_units.rows) / image.height;
    std::vector<double> ratios;
    for (size_t i = 0; i < pt.p0.size(); ++i) {
      if (!pt.keep[i]) continue;
      const Eigen::Vector3d a = Kinv * Eigen::Vector3d(pt.p0[i].x, pt.p0[i].y, 1.0);
      const Eigen::Vector3d rc = R * (Kinv * Eigen::Vector3d(pt.p1[i].x, pt.p1[i].y, 1.0));
      const Eigen::Vector3d q = K * rc;  // where the point would be in prev without the translation
      if (std::hypot(q.x() / q.z() - pt.p0[i].x, q.y() / q.z() - pt.p0[i].y) < min_parallax_px) continue;
      // z R c - w a = -t: z = depth in cur, w = depth in prev (rays with unit z), |t| = 1.
      Eigen::Matrix<double, 3, 2> A;
      A.col(0) = rc;
      A.col(1) = -a;
      const Eigen::Vector2d zw = (A.transpose() * A).ldlt().solve(A.transpose() * (-t));
      if (!(zw(0) > 1e-6 && zw(1) > 1e-6)) continue;
      const int u = std::clamp(static_cast<int>((pt.p1[i].x + 0.5) * sx), 0, depth_units.cols - 1);
      const int v = std::clamp(static_cast<int>((pt.p1[i].y + 0.5) * sy), 0, depth_units.rows - 1);
      const double d = depth_units.at<float>(v, u) * metres_per_unit;
      if (!(d >= 1.0 && d <= o.step_max_depth_m)) continue;
      ratios.push_back(d / zw(0));
    }
    return static_cast<int>(ratios.size()) < o.step_min_points ? 0.0 : Median(std::move(ratios));
  }

  // step_from_depth in Refine: every moving frame whose step no speed set is scaled by the median
  // factor (depth step / odometry step) of the frames with an estimate within step_window, a pair
  // without parallax by its own; its consecutive edge with it, and a skip edge over it by the
  // length-weighted factor of the steps it spans.
  void ScaleStepsFromDepth(const std::vector<PoseGraphEdge*>& consecutive, OdometryTrack* track) {
    const int n = static_cast<int>(track->frames.size());
    step_factor.assign(n, 0.0);
    std::vector<double> len(n, 0.0), factor(n, 0.0), all;
    std::vector<char> own(n, 0);
    for (int i = 1; i < n; ++i) {
      len[i] = consecutive[i]->a_from_b.translation().norm();
      own[i] = WithoutParallax(info[i]);
      if (!(depth_step_m[i] > 0) || len[i] <= 1e-6) continue;
      factor[i] = depth_step_m[i] / len[i];
      if (!own[i]) all.push_back(factor[i]);
    }
    const double overall = all.empty() ? 0.0 : Median(all);
    for (int j = 1; j < n; ++j) {
      const OdometryFrameRecord& r = track->frames[j];
      if (r.is_static || r.scale_source == FrameScaleSource::kSpeed) continue;
      std::vector<double> near;
      for (int i = std::max(1, j - o.step_window); i <= std::min(n - 1, j + o.step_window); ++i) {
        if (factor[i] > 0 && !own[i]) near.push_back(factor[i]);
      }
      const double smoothed = !near.empty() ? Median(near) : overall;
      // A pair without parallax moved less than its neighbours say, never more (its estimate
      // from flow within a pixel is noisy).
      if (own[j] && factor[j] > 0) {
        step_factor[j] = smoothed > 0 ? std::min(factor[j], smoothed) : factor[j];
      } else if (smoothed > 0) {
        step_factor[j] = smoothed;
      }
      // Where the two agree the odometry's step stays (the estimate's own spread is a few %).
      if (step_factor[j] > 0 && std::abs(step_factor[j] - 1) <= o.step_disagreement) step_factor[j] = 0;
    }
    // An edge over several frames (a skip edge) by its steps' factors, each weighed by its length.
    for (PoseGraphEdge& e : track->edges) {
      double scaled = 0, total = 0;
      bool any = false;
      for (int i = e.a + 1; i <= e.b; ++i) {
        any |= step_factor[i] > 0;
        scaled += (step_factor[i] > 0 ? step_factor[i] : 1.0) * len[i];
        total += len[i];
      }
      if (any && total > 1e-9) e.a_from_b.translation() *= scaled / total;
    }
    for (int j = 1; j < n; ++j) {
      if (!(step_factor[j] > 0)) continue;
      track->frames[j].metres_per_unit *= step_factor[j];
      track->frames[j].front_end_speed_mps *= step_factor[j];
    }
  }

  // Without a usable baseline the rotation is still observable: a pure-rotation fit of the tracks
  // (translation direction stays the network's). Fails into the network pose with `why`.
  void RotationOnly(const std::vector<cv::Point2f>& p0, const std::vector<cv::Point2f>& p1, const Intrinsics& k,
                    const Pose3& network_prev_from_cur, const std::string& why, GeometricFrameInfo* fi,
                    Pose3* prev_from_cur) const {
    Eigen::Matrix3d R = network_prev_from_cur.linear().transpose();  // cur_from_prev, initial guess
    const int inliers = FitRotationOnly(p0, p1, k.K(), 2 * o.ransac_threshold_px, &R);
    fi->inliers = inliers;
    if (inliers < o.min_inliers || inliers < 0.5 * p0.size()) {
      fi->reason = why + "; rotation-only fit: " + std::to_string(inliers) + " of " + std::to_string(p0.size()) +
                   " tracks agree";
      return;
    }
    const double gap = RotationAngleRad(Pose3(network_prev_from_cur.linear() * R)) * 180 / M_PI;
    if (gap > o.max_rotation_gap_deg) {
      fi->reason = why + "; rotation-only fit differs from the network's by " + std::to_string(gap) + " deg";
      return;
    }
    fi->source = PoseSource::kGeometryRotation;
    fi->reason = why + " (rotation from the tracks, direction from the network)";
    prev_from_cur->linear() = R.transpose();
    prev_from_cur->translation() = network_prev_from_cur.translation().normalized();
  }

  // Two-view geometry of one pair; fills info and, on success, *prev_from_cur (unit translation).
  // The live tracks, topped up with new corners, are tracked into `cur` (*pt).
  void Estimate(int frame, const cv::Mat& cur, const Intrinsics& k, const Pose3& network_prev_from_cur,
                GeometricFrameInfo* fi, Pose3* prev_from_cur, PairTracks* pt) {
    // Fresh corners every pair (re-anchoring: KLT positions carried over many frames drift, and
    // the pairwise geometry is measurably worse on them); a corner within link_px of where a live
    // track arrived continues that track.
    pt->p0 = Detect(prev_gray);
    pt->ids = LinkToTracks(pt->p0);
    if (!pt->p0.empty()) Track(cur, pt);
    const std::vector<cv::Point2f>& p0 = pt->p0;
    const std::vector<cv::Point2f>& p1 = pt->p1;
    fi->tracks = static_cast<int>(p0.size());
    if (fi->tracks < o.min_inliers) {
      fi->reason = "low texture: " + std::to_string(fi->tracks) + " tracks";
      return;
    }
    std::vector<double> raw;
    for (size_t i = 0; i < p0.size(); ++i) raw.push_back(std::hypot(p1[i].x - p0[i].x, p1[i].y - p0[i].y));
    std::nth_element(raw.begin(), raw.begin() + raw.size() / 2, raw.end());
    if (raw[raw.size() / 2] < o.min_parallax_px) {  // the essential matrix is undefined without motion
      fi->median_flow_px = raw[raw.size() / 2];
      fi->no_parallax = true;
      RotationOnly(p0, p1, k, network_prev_from_cur, "no parallax (no image motion): median flow " +
                   std::to_string(fi->median_flow_px) + " px", fi, prev_from_cur);
      return;
    }
    cv::Mat K;
    cv::eigen2cv(k.K(), K);
    cv::Mat mask;
    const cv::Mat E = cv::findEssentialMat(p0, p1, K, cv::RANSAC, 0.999, o.ransac_threshold_px, mask);
    if (E.rows != 3 || E.cols != 3) {
      fi->reason = "no essential matrix";
      return;
    }
    cv::Mat R, t;
    fi->inliers = cv::recoverPose(E, p0, p1, K, R, t, mask);
    for (size_t i = 0; i < p0.size(); ++i) pt->keep[i] = mask.at<uchar>(static_cast<int>(i)) ? 1 : 0;
    Eigen::Matrix3d Re, Ke = k.K();
    Eigen::Vector3d te;
    cv::cv2eigen(R, Re);
    cv::cv2eigen(t, te);
    {  // Least-squares refinement on the RANSAC inliers (the minimal-sample model is coarse).
      std::vector<Eigen::Vector2d> a, b;
      for (size_t i = 0; i < p0.size(); ++i) {
        if (!mask.at<uchar>(static_cast<int>(i))) continue;
        a.emplace_back((p0[i].x - k.cx) / k.fx, (p0[i].y - k.cy) / k.fy);
        b.emplace_back((p1[i].x - k.cx) / k.fx, (p1[i].y - k.cy) / k.fy);
      }
      if (a.size() >= 8) RefineTwoView(a, b, 0.5 * (k.fx + k.fy), o.ransac_threshold_px, &Re, &te);
    }
    // Parallax: flow left after removing the rotation (the homography K R K^-1 of a pure rotation).
    const Eigen::Matrix3d H = Ke * Re * Ke.inverse();
    std::vector<double> flow;
    for (size_t i = 0; i < p0.size(); ++i) {
      if (!mask.at<uchar>(static_cast<int>(i))) continue;
      const Eigen::Vector3d q = H * Eigen::Vector3d(p0[i].x, p0[i].y, 1.0);
      flow.push_back(std::hypot(q.x() / q.z() - p1[i].x, q.y() / q.z() - p1[i].y));
    }
    if (fi->inliers < o.min_inliers || flow.empty()) {
      RotationOnly(p0, p1, k, network_prev_from_cur, "few essential-matrix inliers: " + std::to_string(fi->inliers), fi,
                   prev_from_cur);
      return;
    }
    std::nth_element(flow.begin(), flow.begin() + flow.size() / 2, flow.end());
    fi->median_flow_px = flow[flow.size() / 2];
    if (fi->median_flow_px < o.min_parallax_px) {
      fi->no_parallax = true;
      RotationOnly(p0, p1, k, network_prev_from_cur, "no parallax (pure rotation or slow): median " +
                   std::to_string(fi->median_flow_px) + " px", fi, prev_from_cur);
      return;
    }
    // recoverPose: x_cur = R x_prev + t, i.e. cur_from_prev; we need prev_from_cur.
    Pose3 p = Pose3::Identity();
    p.linear() = Re.transpose();
    p.translation() = (-Re.transpose() * te).normalized();
    const double rot_gap = RotationAngleRad(Pose3(network_prev_from_cur.linear().transpose() * p.linear())) * 180 / M_PI;
    if (rot_gap > o.max_rotation_gap_deg) {
      fi->reason = "rotation differs from the network's by " + std::to_string(rot_gap) + " deg";
      return;
    }
    const Eigen::Vector3d tn = network_prev_from_cur.translation();
    if (tn.norm() > 1e-9) {
      const double dir_gap = AngleDeg(tn.normalized(), p.translation());
      if (dir_gap > o.max_direction_gap_deg) {
        fi->reason = "direction differs from the network's by " + std::to_string(dir_gap) + " deg";
        const bool recent = last_direction_frame >= 0 && frame - last_direction_frame <= o.continuity_frames;
        if (!o.direction_continuity || !recent) return;
        const double geo_gap = AngleDeg(last_direction, p.translation());
        const double net_gap = AngleDeg(last_direction, tn.normalized());
        if (geo_gap > o.max_direction_gap_deg || net_gap <= o.max_direction_gap_deg) return;
        fi->reason += ", the network's by " + std::to_string(net_gap) + " deg from the last geometric step's (frame " +
                      std::to_string(last_direction_frame) + "), the geometry's " + std::to_string(geo_gap) +
                      " deg: geometry kept";
      }
    }
    fi->source = PoseSource::kGeometry;
    *prev_from_cur = p;
    last_direction = p.translation();
    last_direction_frame = frame;
  }
};

GeometricRefinement::GeometricRefinement(const GeometricRefinementOptions& o) : impl_(std::make_unique<Impl>()) {
  impl_->o = o;
}
GeometricRefinement::~GeometricRefinement() = default;

const std::vector<GeometricFrameInfo>& GeometricRefinement::frames() const { return impl_->info; }
double GeometricRefinement::tracking_seconds() const { return impl_->seconds; }
const std::vector<double>& GeometricRefinement::step_factors() const { return impl_->step_factor; }

Status GeometricRefinement::Observe(int frame, const OdometryFrame& obs, const OdometryTrack& track) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  if (frame != static_cast<int>(m.info.size())) return InvalidArgument("geometry: frames must come in order");
  if (obs.image.empty() || obs.image.type() != CV_8UC3) return InvalidArgument("geometry: frame " + std::to_string(frame) + " has no BGR image");
  cv::Mat gray;
  cv::cvtColor(obs.image, gray, cv::COLOR_BGR2GRAY);
  Intrinsics k = obs.intrinsics;
  if (m.o.image_scale < 1) cv::resize(gray, gray, cv::Size(), m.o.image_scale, m.o.image_scale, cv::INTER_AREA);
  if (k.width != gray.cols || k.height != gray.rows) k = k.Resized(gray.cols, gray.rows);
  m.cur_mask.release();
  if (!obs.feature_mask.empty()) {
    if (obs.feature_mask.type() != CV_8U || obs.feature_mask.size() != obs.image.size()) {
      return InvalidArgument("geometry: frame " + std::to_string(frame) + ": feature mask must be CV_8U at the image size");
    }
    cv::resize(obs.feature_mask, m.cur_mask, gray.size(), 0, 0, cv::INTER_NEAREST);
  }
  GeometricFrameInfo fi;
  Pose3 geo = Pose3::Identity();
  Impl::PairTracks pt;
  m.camera = {k.fx, k.fy, k.cx, k.cy};
  m.obs.resize(frame + 1);
  bool tracked = false;
  if (frame == 0 || m.prev_gray.empty()) {
    fi.reason = "first frame";
  } else if (track.frames[frame].is_static) {
    fi.source = PoseSource::kStatic;
    fi.reason = "static";
  } else {
    const PoseGraphEdge* edge = nullptr;
    for (auto it = track.edges.rbegin(); it != track.edges.rend(); ++it) {
      if (it->a == frame - 1 && it->b == frame) {
        edge = &*it;
        break;
      }
    }
    if (!edge) return InvalidArgument("geometry: frame " + std::to_string(frame) + " has no odometry edge");
    try {
      m.Estimate(frame, gray, k, edge->a_from_b, &fi, &geo, &pt);
      tracked = true;
    } catch (const cv::Exception& e) {
      fi = GeometricFrameInfo();
      fi.reason = std::string("OpenCV error: ") + e.what();
      fi.reason.erase(std::remove(fi.reason.begin(), fi.reason.end(), '\n'), fi.reason.end());
    }
  }
  // Tracks live on into the next pair; where the geometry used them they become observations.
  m.carried.clear();
  m.carried_ids.clear();
  if (tracked) {
    const bool used = fi.source == PoseSource::kGeometry || fi.source == PoseSource::kGeometryRotation;
    for (size_t i = 0; i < pt.p0.size(); ++i) {
      if (!pt.keep[i]) continue;
      m.carried.push_back(pt.p1[i]);
      m.carried_ids.push_back(pt.ids[i]);
      if (!used) continue;
      auto last = m.last_obs_frame.find(pt.ids[i]);
      if (last == m.last_obs_frame.end() || last->second != frame - 1) {
        m.obs[frame - 1].push_back({pt.ids[i], Eigen::Vector2d(pt.p0[i].x, pt.p0[i].y)});
      }
      m.obs[frame].push_back({pt.ids[i], Eigen::Vector2d(pt.p1[i].x, pt.p1[i].y)});
      m.last_obs_frame[pt.ids[i]] = frame;
    }
  }
  // step_from_depth: a geometric pair's step; a pair without parallax (slow, or stopped while the
  // network still sees motion) gets its own from every track, with the network's direction.
  double depth_step = 0;
  const OdometryFrameRecord& rec = track.frames[frame];
  const bool no_parallax = WithoutParallax(fi);
  if (m.o.step_from_depth && tracked && (fi.source == PoseSource::kGeometry || no_parallax) &&
      rec.scale_source != FrameScaleSource::kSpeed && !obs.depth_units.empty() && obs.depth_units.type() == CV_32F &&
      rec.depth_metres_per_unit > 0) {
    depth_step = m.StepFromDepth(pt, k, geo, obs.depth_units, rec.depth_metres_per_unit, gray.size(),
                                 no_parallax ? 0.0 : m.o.step_min_parallax_px);
  }
  m.depth_step_m.push_back(depth_step);
  m.info.push_back(fi);
  m.geo_prev_from_cur.push_back(geo);
  m.prev_gray = gray;
  m.prev_mask = m.cur_mask;
  m.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return Status::Ok();
}

std::optional<Pose3> GeometricRefinement::PairwisePose(int frame) const {
  if (!ReplacesPose(frame)) return std::nullopt;
  return impl_->geo_prev_from_cur[frame];
}

bool GeometricRefinement::ReplacesPose(int frame) const {
  const std::vector<GeometricFrameInfo>& info = impl_->info;
  return frame > 0 && frame < static_cast<int>(info.size()) &&
         (info[frame].source == PoseSource::kGeometry || info[frame].source == PoseSource::kGeometryRotation);
}

Status GeometricRefinement::Refine(OdometryTrack* track) {
  Impl& m = *impl_;
  const int n = static_cast<int>(track->frames.size());
  if (static_cast<int>(m.info.size()) != n) return InvalidArgument("geometry: observed " + std::to_string(m.info.size()) + " of " + std::to_string(n) + " frames");
  std::vector<PoseGraphEdge*> consecutive(n, nullptr);
  for (PoseGraphEdge& e : track->edges) {
    if (e.b - e.a == 1) consecutive[e.b] = &e;
  }
  for (int i = 1; i < n; ++i) {
    if (!consecutive[i]) return InvalidArgument("geometry: frame " + std::to_string(i) + " has no consecutive edge");
  }
  if (m.o.step_from_depth) m.ScaleStepsFromDepth(consecutive, track);
  for (int b = 1; b < n; ++b) {
    PoseGraphEdge& e = *consecutive[b];
    if (!ReplacesPose(e.b)) continue;
    const double len = e.a_from_b.translation().norm();
    const Pose3& g = m.geo_prev_from_cur[e.b];
    e.a_from_b.linear() = g.linear();
    if (m.info[e.b].source == PoseSource::kGeometry) e.a_from_b.translation() = g.translation() * len;
    e.sigma_rotation_rad = m.o.sigma_rotation_rad;
  }
  for (int i = 1; i < n; ++i) track->world_from_cam[i] = track->world_from_cam[i - 1] * consecutive[i]->a_from_b;
  if (m.o.ba_window >= 3 && n >= 3) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int end = std::min(m.o.ba_window, n) - 1;; end = std::min(n - 1, end + m.o.ba_stride)) {
      m.AdjustWindow(std::max(0, end - m.o.ba_window + 1), end, consecutive, track);
      if (end == n - 1) break;
    }
    // The adjusted poses become the consecutive edges; the chain is rebuilt from the edges (frames
    // after the last accepted window follow the new poses with their own relative motion).
    for (int i = 1; i < n; ++i) {
      if (!m.info[i].bundle_adjusted || track->frames[i].is_static) continue;
      Pose3 rel = track->world_from_cam[i - 1].inverse() * track->world_from_cam[i];
      rel.linear() = Eigen::Quaterniond(rel.linear()).normalized().toRotationMatrix();
      consecutive[i]->a_from_b = rel;
      consecutive[i]->sigma_rotation_rad = m.o.sigma_rotation_rad;
    }
    for (int i = 1; i < n; ++i) track->world_from_cam[i] = track->world_from_cam[i - 1] * consecutive[i]->a_from_b;
    m.ba_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  for (int i = 0; i < n; ++i) {
    track->frames[i].pose_source = PoseSourceName(m.info[i].source);
    track->frames[i].pose_inliers = m.info[i].inliers;
    std::string note = m.info[i].reason;
    const std::string ba = m.info[i].bundle_adjusted ? "bundle-adjusted" : m.info[i].bundle_adjustment_note;
    if (!ba.empty()) note += (note.empty() ? "" : "; ") + ba;
    if (i < static_cast<int>(m.step_factor.size()) && m.step_factor[i] > 0) {
      char f[64];
      std::snprintf(f, sizeof(f), "step x%.3f from the depth", m.step_factor[i]);
      note += (note.empty() ? "" : "; ") + std::string(f);
    }
    track->frames[i].pose_note = note;
  }
  return Status::Ok();
}

Status SparseDepthOptions::Validate(const std::string& ctx) const {
  if (min_observations < 2) return InvalidArgument(ctx + ".sparse_min_observations must be >= 2");
  if (!(min_angle_deg > 0 && min_angle_deg < 45)) {
    return InvalidArgument(ctx + ".sparse_min_angle_deg must be in (0, 45)");
  }
  if (!(max_error_px > 0)) return InvalidArgument(ctx + ".sparse_max_error_px must be > 0");
  if (!(min_depth_m > 0 && max_depth_m > min_depth_m)) {
    return InvalidArgument(ctx + ".sparse_max_depth_m must be above the minimum depth (" + std::to_string(min_depth_m) +
                           " m)");
  }
  return Status::Ok();
}

SparseDepthFrames GeometricRefinement::TriangulatedDepth(const std::vector<Pose3>& world_from_cam,
                                                          const SparseDepthOptions& o) const {
  const Impl& m = *impl_;
  const int n = static_cast<int>(m.obs.size());
  SparseDepthFrames out(n);
  if (static_cast<int>(world_from_cam.size()) != n) return out;
  std::map<int, std::vector<BaObservation>> by_id;
  for (int f = 0; f < n; ++f) {
    for (const Impl::TrackObs& t : m.obs[f]) by_id[t.id].push_back({f, 0, t.px});
  }
  const double s = m.o.image_scale;
  for (const auto& [id, list] : by_id) {
    if (static_cast<int>(list.size()) < o.min_observations) continue;
    Eigen::Vector3d x;
    if (!TriangulatePoint(m.camera, world_from_cam, list, o.min_depth_m, o.max_error_px, &x)) continue;
    double angle = 0;
    for (size_t i = 0; i < list.size(); ++i) {
      const Eigen::Vector3d a = (x - world_from_cam[list[i].frame].translation()).normalized();
      for (size_t j = i + 1; j < list.size(); ++j) {
        const Eigen::Vector3d b = (x - world_from_cam[list[j].frame].translation()).normalized();
        angle = std::max(angle, std::acos(std::clamp(a.dot(b), -1.0, 1.0)));
      }
    }
    angle *= 180 / M_PI;
    if (angle < o.min_angle_deg) continue;
    std::vector<SparseDepthPoint> pts;
    for (const BaObservation& ob : list) {
      const Pose3& w = world_from_cam[ob.frame];
      const double z = (w.linear().transpose() * (x - w.translation())).z();
      if (!(z >= o.min_depth_m && z <= o.max_depth_m)) {
        pts.clear();
        break;
      }
      pts.push_back({static_cast<float>((ob.px.x() + 0.5) / s - 0.5), static_cast<float>((ob.px.y() + 0.5) / s - 0.5),
                     static_cast<float>(z), static_cast<float>(std::min(4.0, angle / o.min_angle_deg))});
    }
    for (size_t i = 0; i < pts.size(); ++i) out[list[i].frame].push_back(pts[i]);
  }
  return out;
}

double GeometricRefinement::bundle_adjustment_seconds() const { return impl_->ba_seconds; }
int GeometricRefinement::bundle_adjustment_windows() const { return impl_->ba_windows; }

}  // namespace movedepth
