// Geometric pose refinement (mapping/geometric_refinement.h): feature tracks and the essential
// matrix recover the true relative rotation of the synthetic sample from noisy network poses;
// degenerate pairs fall back to the network pose with a reason.
#include "movedepth/mapping/geometric_refinement.h"

#include <algorithm>
#include <random>

#include "mapping/mapping_fixtures.h"

namespace movedepth {
namespace {

using namespace mapping_test;  // NOLINT

double AngleDeg(const Pose3& a, const Pose3& b) { return RotationAngleRad(Pose3(a.linear().transpose() * b.linear())) * 180 / M_PI; }

// The refinement over sample frames [first, end): network poses = the truth rotated by
// `noise_deg` per axis (a poor pose network), translation in network units; with `masked`, the
// sample's moving-car masks as feature masks.
struct SampleRun {
  OdometryResult result;
  std::vector<GeometricFrameInfo> info;
  std::vector<double> rotation_error_deg;  // per frame first+1..end-1, against the truth
  std::vector<Pose3> gt;
  int ba_windows = 0;
  SparseDepthFrames sparse, sparse_true_poses;  // TriangulatedDepth with the result's / the true poses
  SparseDepthFrames sparse_wrong_size;          // with one pose too few
};

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
// With `on`: the odometry gets the sample's dense ground-truth depth / kDepthUnits as its depth
// (network units) and a translation pose_units_factor x the depth's units; and, with drop_speed,
// no known speed.
struct NoSpeed {
  bool on = false;
  bool drop_speed = true;
  double pose_units_factor = 1.0;
  std::vector<int> phantom_motion;  // frames where the network reports 1 m forward whatever the truth
};
constexpr double kDepthUnits = 20.0;  // metres per depth unit

SampleRun RunOnSample(int first, int end, bool masked, double noise_deg,
                      const GeometricRefinementOptions& go = GeometricRefinementOptions{},
                      const std::string& drive = SampleDrive(), const std::vector<int>& reversed = {},
                      const NoSpeed& no_speed = {}) {
  FrameSourceOptions so;
  so.path = drive;
  auto src = OpenFrameSource(so);
  EXPECT_TRUE(src.ok()) << src.status().message();
  OdometryOptions oo;
  oo.pose_graph = false;  // compare the refined chain itself
  auto odo = MetricOdometry::Create(oo).value();
  auto geo = std::make_unique<GeometricRefinement>(go);
  const GeometricRefinement* g = geo.get();
  odo->AddRefinement(std::move(geo));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, noise_deg * M_PI / 180);
  std::vector<Pose3> gt;
  for (int i = first; i < end; ++i) {
    Result<Frame> f = (*src)->Read(i);
    EXPECT_TRUE(f.ok());
    gt.push_back(*(*src)->GroundTruthWorldFromCam(i));
    OdometryFrame obs;
    obs.timestamp_s = f->timestamp_s;
    obs.known_speed_mps = f->speed_mps;
    obs.image = f->image;
    obs.intrinsics = (*src)->intrinsics();
    if (i > first) {
      Pose3 rel = gt[gt.size() - 2].inverse() * gt.back();
      rel.linear() = rel.linear() * Eigen::AngleAxisd(noise(rng), Eigen::Vector3d::UnitY()).toRotationMatrix() *
                     Eigen::AngleAxisd(noise(rng), Eigen::Vector3d::UnitX()).toRotationMatrix();
      rel.translation() *= 0.05;  // network units
      // A network that returns these frames' motion backwards.
      if (std::find(reversed.begin(), reversed.end(), i) != reversed.end()) rel.translation() *= -1.0;
      obs.cam_prev_from_cam_cur_units = rel;
    }
    if (no_speed.on) {
      if (no_speed.drop_speed) obs.known_speed_mps.reset();
      Result<cv::Mat> gt_depth = SampleGtDepth(i);
      EXPECT_TRUE(gt_depth.ok());
      if (gt_depth.ok()) obs.depth_units = *gt_depth / kDepthUnits;
      obs.cam_prev_from_cam_cur_units.translation() *= (1.0 / kDepthUnits) / 0.05 * no_speed.pose_units_factor;
      const auto& pm = no_speed.phantom_motion;
      if (std::find(pm.begin(), pm.end(), i) != pm.end()) {
        obs.cam_prev_from_cam_cur_units.translation() = Eigen::Vector3d(0, 0, 1.0 / kDepthUnits);
      }
    }
    if (masked) {
      char name[32];
      std::snprintf(name, sizeof(name), "/%010d.png", i);
      cv::Mat m = cv::imread(SampleDrive() + "/moving_masks/image_02" + name, cv::IMREAD_GRAYSCALE);
      EXPECT_FALSE(m.empty());
      obs.feature_mask = m == 0;  // 255 in the file = a moving car
    }
    EXPECT_TRUE(odo->AddFrame(obs).ok());
  }
  Result<OdometryResult> r = odo->Finish();
  EXPECT_TRUE(r.ok()) << r.status().message();
  SampleRun run;
  run.info = g->frames();
  run.ba_windows = g->bundle_adjustment_windows();
  run.gt = gt;
  run.result = std::move(r).value();
  run.sparse = g->TriangulatedDepth(run.result.track.world_from_cam, SparseDepthOptions{});
  run.sparse_true_poses = g->TriangulatedDepth(gt, SparseDepthOptions{});
  run.sparse_wrong_size = g->TriangulatedDepth(std::vector<Pose3>(gt.begin() + 1, gt.end()), SparseDepthOptions{});
  for (size_t i = 1; i < gt.size(); ++i) {
    const auto& w = run.result.track.world_from_cam;
    run.rotation_error_deg.push_back(AngleDeg(w[i - 1].inverse() * w[i], gt[i - 1].inverse() * gt[i]));
  }
  return run;
}

TEST(GeometricRefinement, RecoversTheRotationOfTheSampleFromNoisyNetworkPoses) {
  const int n = 24;
  const SampleRun run = RunOnSample(0, n, false, 0.3);
  std::vector<double> err;
  for (int i = 1; i < n; ++i) {
    const GeometricFrameInfo& fi = run.info[i];
    EXPECT_EQ(run.result.track.frames[i].pose_source, PoseSourceName(fi.source));
    if (fi.source != PoseSource::kGeometry) continue;
    err.push_back(run.rotation_error_deg[i - 1]);
    EXPECT_GT(fi.inliers, 30) << "frame " << i;
  }
  ASSERT_GE(err.size(), static_cast<size_t>(n / 2)) << "the sample moves through textured streets: most pairs have geometry";
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  EXPECT_LT(err[err.size() / 2], 0.05) << "median per-frame rotation error, degrees";
  EXPECT_EQ(run.result.track.skip_edges, 0);
}

// A network that returns the motion of frames 8 and 15 backwards: with direction_continuity
// (default) the geometry keeps those frames (its direction agrees with the previous geometric
// step's, the network's does not), with a reason naming both gaps, and the chain moves forwards
// there as the truth does; without it they fall back to the network's reversed step.
TEST(GeometricRefinement, AReversedNetworkDirectionLosesToTheLastGeometricStep) {
  const int n = 20;
  const std::vector<int> reversed = {8, 15};
  GeometricRefinementOptions off;
  off.direction_continuity = false;
  const SampleRun with = RunOnSample(0, n, false, 0.3, GeometricRefinementOptions{}, SampleDrive(), reversed);
  const SampleRun without = RunOnSample(0, n, false, 0.3, off, SampleDrive(), reversed);
  for (int i : reversed) {
    ASSERT_EQ(with.info[i - 1].source, PoseSource::kGeometry) << "frame " << i - 1 << ": " << with.info[i - 1].reason;
    EXPECT_EQ(with.info[i].source, PoseSource::kGeometry) << "frame " << i << ": " << with.info[i].reason;
    EXPECT_NE(with.info[i].reason.find("geometry kept"), std::string::npos) << with.info[i].reason;
    EXPECT_NE(with.info[i].reason.find("direction differs from the network's by 1"), std::string::npos)
        << with.info[i].reason;
    EXPECT_EQ(without.info[i].source, PoseSource::kNetwork) << "frame " << i << ": " << without.info[i].reason;
    // The step's direction against the truth's (prev_from_cur, unit).
    auto step_gap_deg = [&](const SampleRun& r) {
      const auto& w = r.result.track.world_from_cam;
      const Eigen::Vector3d est = (w[i - 1].inverse() * w[i]).translation().normalized();
      const Eigen::Vector3d truth = (r.gt[i - 1].inverse() * r.gt[i]).translation().normalized();
      return std::acos(std::clamp(est.dot(truth), -1.0, 1.0)) * 180 / M_PI;
    };
    EXPECT_LT(step_gap_deg(with), 10.0) << "frame " << i;
    EXPECT_GT(step_gap_deg(without), 170.0) << "frame " << i;
  }
  // Frames the network gets right are the same either way.
  for (int i = 1; i < n; ++i) {
    if (std::find(reversed.begin(), reversed.end(), i) != reversed.end()) continue;
    EXPECT_EQ(with.info[i].source, without.info[i].source) << "frame " << i;
  }
}

// No speed, and a pose network whose translation is 0.6x its depth network's units (as the
// shipped model's on real images): the camera-height scale makes the written depth metric but the
// steps 40 % short. step_from_depth takes the steps from the tracks against that depth: each moving
// step within 5 % of the truth in the depth's metres (metres x the depth's scale error) by the
// median, the path within 5 %; off, 0.6x. A frame it scaled says so in its note. A known speed,
// or a pose network within step_disagreement of its depth's units, leaves every pose as it was.
TEST(GeometricRefinement, StepFromDepthFollowsTheDepthNotThePoseNetsUnits) {
  const int n = 36;
  NoSpeed short_pose;
  short_pose.on = true;
  short_pose.pose_units_factor = 0.6;
  GeometricRefinementOptions off;
  off.step_from_depth = false;
  const SampleRun with = RunOnSample(0, n, false, 0.3, GeometricRefinementOptions{}, SampleDrive(), {}, short_pose);
  const SampleRun without = RunOnSample(0, n, false, 0.3, off, SampleDrive(), {}, short_pose);
  auto step_ratios = [&](const SampleRun& r, double* path_ratio) {
    std::vector<double> ratios;
    double est = 0, truth = 0;
    for (int i = 1; i < n; ++i) {
      const OdometryFrameRecord& rec = r.result.track.frames[i];
      EXPECT_FALSE(rec.known_speed_mps.has_value());
      const auto& w = r.result.track.world_from_cam;
      // The truth in the written depth's metres: its scale is the camera height's estimate.
      const double t = (r.gt[i - 1].inverse() * r.gt[i]).translation().norm() * rec.depth_metres_per_unit / kDepthUnits;
      const double e = (w[i - 1].inverse() * w[i]).translation().norm();
      est += e;
      truth += t;
      if (!rec.is_static && t > 0.3) ratios.push_back(e / t);
    }
    *path_ratio = est / truth;
    return ratios;
  };
  double path_with = 0, path_without = 0;
  const std::vector<double> rw = step_ratios(with, &path_with), rwo = step_ratios(without, &path_without);
  ASSERT_GE(rw.size(), 20u) << "the sample moves on most frames";
  std::printf("steps / truth, median: step_from_depth %.4f (path %.4f), off %.4f (path %.4f)\n", Median(rw), path_with,
              Median(rwo), path_without);
  EXPECT_NEAR(Median(rw), 1.0, 0.05);
  EXPECT_NEAR(path_with, 1.0, 0.05);
  EXPECT_NEAR(Median(rwo), 0.6, 0.05);
  int noted = 0;
  for (int i = 1; i < n; ++i) {
    const bool scaled = with.result.track.frames[i].pose_note.find("from the depth") != std::string::npos;
    noted += scaled;
    if (with.result.track.frames[i].is_static) {
      EXPECT_FALSE(scaled) << "frame " << i;
    }
    EXPECT_EQ(without.result.track.frames[i].pose_note.find("from the depth"), std::string::npos);
  }
  EXPECT_GE(noted, 20);
  // With the speed known nothing changes: the speed sets the step.
  NoSpeed with_speed = short_pose;
  with_speed.drop_speed = false;
  const SampleRun speed_on = RunOnSample(0, n, false, 0.3, GeometricRefinementOptions{}, SampleDrive(), {}, with_speed);
  const SampleRun speed_off = RunOnSample(0, n, false, 0.3, off, SampleDrive(), {}, with_speed);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(speed_on.result.track.frames[i].pose_note.find("from the depth"), std::string::npos);
    EXPECT_TRUE(speed_on.result.track.world_from_cam[i].isApprox(speed_off.result.track.world_from_cam[i], 1e-12));
  }
  // A pose network 5 % off its depth's units agrees within step_disagreement: the steps stay.
  NoSpeed near_pose = short_pose;
  near_pose.pose_units_factor = 0.95;
  const SampleRun near_on = RunOnSample(0, n, false, 0.3, GeometricRefinementOptions{}, SampleDrive(), {}, near_pose);
  const SampleRun near_off = RunOnSample(0, n, false, 0.3, off, SampleDrive(), {}, near_pose);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(near_on.result.track.frames[i].pose_note.find("from the depth"), std::string::npos) << "frame " << i;
    EXPECT_TRUE(near_on.result.track.world_from_cam[i].isApprox(near_off.result.track.world_from_cam[i], 1e-12));
  }
  GeometricRefinementOptions bad;
  bad.step_max_depth_m = 0.5;
  EXPECT_NE(bad.Validate().message().find("step_max_depth_m"), std::string::npos);
}

// No speed, and a pose network that still reports 1 m a frame as the sample pulls away from its
// stop (frames 33 and 34 move 0.021 and 0.063 m; the images show under a pixel of flow): those
// pairs have no parallax, so each takes its own step from the depth, within 2 cm of the truth;
// off, the phantom metre stays.
TEST(GeometricRefinement, StepFromDepthStopsAPoseNetThatStillMoves) {
  const int n = 36;
  NoSpeed phantom;
  phantom.on = true;
  phantom.phantom_motion = {33, 34};
  GeometricRefinementOptions off;
  off.step_from_depth = false;
  const SampleRun with = RunOnSample(0, n, false, 0.3, GeometricRefinementOptions{}, SampleDrive(), {}, phantom);
  const SampleRun without = RunOnSample(0, n, false, 0.3, off, SampleDrive(), {}, phantom);
  for (int i : phantom.phantom_motion) {
    ASSERT_EQ(with.info[i].source, PoseSource::kGeometryRotation) << "frame " << i << ": " << with.info[i].reason;
    ASSERT_EQ(with.info[i].reason.rfind("no parallax", 0), 0u) << with.info[i].reason;
    auto step = [&](const SampleRun& r) {
      const auto& w = r.result.track.world_from_cam;
      return (w[i - 1].inverse() * w[i]).translation().norm();
    };
    const double truth = (with.gt[i - 1].inverse() * with.gt[i]).translation().norm();
    const double scale = with.result.track.frames[i].depth_metres_per_unit / kDepthUnits;  // depth's metres
    std::printf("frame %d: truth %.3f m, with the rule %.3f m, without %.3f m\n", i, truth * scale, step(with),
                step(without));
    EXPECT_NEAR(step(with), truth * scale, 0.02) << "frame " << i;
    EXPECT_GT(step(without), 0.5) << "frame " << i;
    EXPECT_NE(with.result.track.frames[i].pose_note.find("from the depth"), std::string::npos);
  }
}

// The smallest ground-truth depth within 1 px of q's pixel (corners sit on depth edges); 0: none.
float NearestDepthWithin1Px(const cv::Mat& gt, const SparseDepthPoint& q) {
  const int x = static_cast<int>(std::lround(q.u)), y = static_cast<int>(std::lround(q.v));
  float z = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int xx = std::clamp(x + dx, 0, gt.cols - 1), yy = std::clamp(y + dy, 0, gt.rows - 1);
      const float g = gt.at<float>(yy, xx);
      if (g > 0 && (z == 0 || g < z)) z = g;
    }
  }
  return z;
}

// The tracks the geometry used, triangulated with the refined trajectory, give the scene's depth
// where they were seen: against the dense ground truth (the smallest depth within 1 px, as corners
// sit on depth edges) half the points are within 3 %, and with the true poses as well; the weights
// follow the ray angle; poses of the wrong count give nothing.
TEST(GeometricRefinement, TriangulatedTracksGiveTheSceneDepth) {
  const int first = 0, n = 24;
  const SampleRun run = RunOnSample(first, n, true, 0.3);
  ASSERT_EQ(run.sparse.size(), static_cast<size_t>(n));
  // Tracking at half the resolution: the points come back in the input image's pixels.
  GeometricRefinementOptions half;
  half.image_scale = 0.5;
  const SampleRun run_half = RunOnSample(first, n, true, 0.3, half);
  // Bounds per run: measured 0.023 / 0.057 with the refined poses, 0.021 / 0.055 with the true ones,
  // 0.088 / 0.228 tracking at half size (coarser tracks; left at tracking pixels, unconverted, the
  // points landed on other surfaces: median 0.61).
  const struct {
    const SparseDepthFrames* frames;
    double median, p75;
  } runs[] = {{&run.sparse, 0.03, 0.08}, {&run.sparse_true_poses, 0.03, 0.08}, {&run_half.sparse, 0.15, 0.35}};
  for (const auto& r : runs) {
    const SparseDepthFrames* frames = r.frames;
    std::vector<double> rel;
    int frames_with_points = 0;
    for (int i = 0; i < n; ++i) {
      const std::vector<SparseDepthPoint>& pts = (*frames)[i];
      frames_with_points += !pts.empty();
      if (pts.empty()) continue;
      Result<cv::Mat> gt = SampleGtDepth(first + i);
      ASSERT_TRUE(gt.ok()) << gt.status().message();
      for (const SparseDepthPoint& q : pts) {
        EXPECT_GE(q.weight, 1.0f);
        EXPECT_LE(q.weight, 4.0f);
        EXPECT_GE(q.depth_m, 1.0f);
        EXPECT_LE(q.depth_m, 80.0f);
        const int x = static_cast<int>(std::lround(q.u)), y = static_cast<int>(std::lround(q.v));
        ASSERT_TRUE(x >= 0 && y >= 0 && x < gt->cols && y < gt->rows) << "frame " << i << ": " << q.u << "," << q.v;
        const float z = NearestDepthWithin1Px(*gt, q);
        if (z > 0) rel.push_back(std::abs(q.depth_m / z - 1));
      }
    }
    EXPECT_GE(frames_with_points, n - 4) << "a textured street: tracks in (nearly) every frame";
    ASSERT_GE(rel.size(), static_cast<size_t>(20 * n)) << "points with ground truth";
    std::sort(rel.begin(), rel.end());
    const double median = rel[rel.size() / 2], p75 = rel[rel.size() * 3 / 4];
    std::printf("triangulated depth: %zu points, relative error median %.4f, 75th percentile %.4f\n", rel.size(),
                median, p75);
    EXPECT_LT(median, r.median);
    EXPECT_LT(p75, r.p75);
  }
  for (const auto& pts : run.sparse_wrong_size) EXPECT_TRUE(pts.empty());
  SparseDepthOptions bad;
  bad.min_angle_deg = 0;
  EXPECT_NE(bad.Validate().message().find("geometry.sparse_min_angle_deg"), std::string::npos);
}

// The real drive: 60 frames posed from noisy OXTS poses, the tracks triangulated with the refined
// trajectory, against the velodyne depth (Eigen protocol, within 1 px): half the points within
// 4 %, three quarters within 10 % (measured: 196 points in 9 scanned frames, median 0.030, 75th
// percentile 0.046).
TEST(GeometricRefinement, TriangulatedTracksAgreeWithTheLidarOnKitti) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  const std::string drive = testing::KittiDriveDir();
  const int first = 0, n = 60;
  const SampleRun run = RunOnSample(first, first + n, false, 0.3, GeometricRefinementOptions{}, drive);
  auto src = KittiRawSource::Open(drive, 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  std::vector<double> rel;
  int scans = 0;
  for (int i = 0; i < n; ++i) {
    if (run.sparse[i].empty()) continue;
    Result<cv::Mat> gt = (*src)->GroundTruthDepth(first + i);
    if (!gt.ok()) continue;  // frames without a scan
    ++scans;
    for (const SparseDepthPoint& q : run.sparse[i]) {
      const float z = NearestDepthWithin1Px(*gt, q);
      if (z > 0) rel.push_back(std::abs(q.depth_m / z - 1));
    }
  }
  ASSERT_GE(scans, 5) << "the drive has a scan every ~6 frames";
  ASSERT_GE(rel.size(), 100u) << "points on LiDAR pixels";
  std::sort(rel.begin(), rel.end());
  const double median = rel[rel.size() / 2], p75 = rel[rel.size() * 3 / 4];
  std::printf("KITTI: %zu points on LiDAR pixels in %d frames, relative error median %.4f, 75th percentile %.4f\n",
              rel.size(), scans, median, p75);
  EXPECT_LT(median, 0.04);
  EXPECT_LT(p75, 0.10);
}

// Frames 15-20 of the sample have a moving car filling up to 13 % of the image: RANSAC keeps it
// out of the pose, and masking it (the moving-object cue) changes little.
TEST(GeometricRefinement, AMovingCarDoesNotPullThePose) {
  const std::vector<double> plain = RunOnSample(13, 22, false, 0.0).rotation_error_deg;
  const std::vector<double> masked = RunOnSample(13, 22, true, 0.0).rotation_error_deg;
  ASSERT_EQ(plain.size(), masked.size());
  double sum_plain = 0, sum_masked = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    EXPECT_LT(plain[i], 0.15) << "frame " << 14 + i << " without the mask";
    EXPECT_LT(masked[i], 0.15) << "frame " << 14 + i << " with the mask";
    sum_plain += plain[i];
    sum_masked += masked[i];
  }
  std::printf("mean rotation error over the car's frames: %.4f deg unmasked, %.4f deg masked\n",
              sum_plain / plain.size(), sum_masked / masked.size());
  EXPECT_LT(std::abs(sum_plain - sum_masked) / plain.size(), 0.03);
}

// The whole sample (cruise, braking, a stop, pulling away) with windowed bundle adjustment: the
// per-frame rotation stays as good as the pairwise geometry's, the stop does not move, and the
// end position is no worse.
TEST(GeometricRefinement, BundleAdjustmentKeepsRotationAndStopsStill) {
  GeometricRefinementOptions pairwise, ba;
  pairwise.ba_window = 0;
  ba.ba_window = 7;
  const SampleRun pair = RunOnSample(0, 36, false, 0.3, pairwise);
  const SampleRun win = RunOnSample(0, 36, false, 0.3, ba);
  EXPECT_EQ(pair.ba_windows, 0);
  EXPECT_GT(win.ba_windows, 5);
  int adjusted = 0;
  for (const GeometricFrameInfo& fi : win.info) adjusted += fi.bundle_adjusted;
  const auto end_error = [](const SampleRun& r) {
    const Pose3 a = r.result.track.world_from_cam.back(), b = r.gt.back();
    return (a.translation() - b.translation()).norm();
  };
  std::printf("median per-frame rotation error: pairwise %.4f deg, windowed BA %.4f deg (%d frames adjusted, %d "
              "windows); end position error %.3f vs %.3f m\n",
              Median(pair.rotation_error_deg), Median(win.rotation_error_deg), adjusted, win.ba_windows,
              end_error(pair), end_error(win));
  EXPECT_GT(adjusted, 18);
  EXPECT_LT(Median(win.rotation_error_deg), 0.05);
  EXPECT_LT(Median(win.rotation_error_deg), 1.2 * Median(pair.rotation_error_deg) + 0.005);
  EXPECT_LT(end_error(win), end_error(pair) + 0.05);
  // Over the stop (speed 0 on consecutive frames) the camera stays where it stopped.
  int stopped = 0;
  const auto& w = win.result.track.world_from_cam;
  for (size_t i = 1; i < w.size(); ++i) {
    if (!win.result.track.frames[i].is_static) continue;
    ++stopped;
    EXPECT_LT((w[i].translation() - w[i - 1].translation()).norm(), 0.01) << "frame " << i;
  }
  EXPECT_GE(stopped, 3);
  for (const Pose3& p : w) EXPECT_LT((p.linear().transpose() * p.linear() - Eigen::Matrix3d::Identity()).norm(), 1e-9);
}

OdometryFrame Still(const cv::Mat& image, double t, double speed) {
  OdometryFrame f;
  f.timestamp_s = t;
  f.known_speed_mps = speed;
  f.image = image;
  f.intrinsics = Intrinsics{300, 300, image.cols / 2.0 - 0.5, image.rows / 2.0 - 0.5, image.cols, image.rows};
  f.cam_prev_from_cam_cur_units.translation() = Eigen::Vector3d(0, 0, 0.05);
  return f;
}

TEST(GeometricRefinement, DegeneratePairsFallBackToTheNetworkWithAReason) {
  cv::Mat textured(192, 640, CV_8UC3);
  cv::randu(textured, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(textured, textured, cv::Size(5, 5), 1.5);
  const cv::Mat flat(192, 640, CV_8UC3, cv::Scalar::all(128));
  struct Case {
    cv::Mat a, b;
    double speed;
    PoseSource expect;
    std::string reason;
  };
  const std::vector<Case> cases = {
      // Moving by the speed but no image motion: the rotation (identity) from the tracks.
      {textured, textured, 10.0, PoseSource::kGeometryRotation, "no parallax"},
      {flat, flat, 10.0, PoseSource::kNetwork, "low texture"},
      {textured, textured, 0.0, PoseSource::kStatic, "static"},
  };
  for (const Case& c : cases) {
    auto odo = MetricOdometry::Create(OdometryOptions{});
    ASSERT_TRUE(odo.ok());
    auto geo = std::make_unique<GeometricRefinement>(GeometricRefinementOptions{});
    const GeometricRefinement* g = geo.get();
    (*odo)->AddRefinement(std::move(geo));
    ASSERT_TRUE((*odo)->AddFrame(Still(c.a, 0.0, c.speed)).ok());
    ASSERT_TRUE((*odo)->AddFrame(Still(c.b, 0.1, c.speed)).ok());
    Result<OdometryResult> r = (*odo)->Finish();
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_EQ(g->frames()[1].source, c.expect) << c.reason;
    EXPECT_NE(g->frames()[1].reason.find(c.reason), std::string::npos) << g->frames()[1].reason;
    EXPECT_EQ(r->track.frames[1].pose_note, g->frames()[1].reason);
    // The network (or static) pose is kept: no jump.
    const double expect_len = c.expect == PoseSource::kStatic ? 0.0 : 1.0;  // 10 m/s x 0.1 s
    EXPECT_NEAR(r->track.world_from_cam[1].translation().norm(), expect_len, 1e-6);
    if (c.expect == PoseSource::kGeometryRotation) {
      EXPECT_LT(RotationAngleRad(r->track.world_from_cam[1]) * 180 / M_PI, 0.02);
    }
  }
  // A pure rotation (2 deg about the camera's y axis, no baseline): the rotation-only fit finds it
  // although the network says 0.5 deg.
  {
    const Intrinsics k = Still(textured, 0, 0).intrinsics;
    const double yaw = 2.0 * M_PI / 180;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix();  // cur_from_prev
    const Eigen::Matrix3d H = k.K() * R * k.K().inverse();
    cv::Mat Hcv(3, 3, CV_64F), rotated;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) Hcv.at<double>(i, j) = H(i, j);
    cv::warpPerspective(textured, rotated, Hcv, textured.size(), cv::INTER_LINEAR);
    auto odo = MetricOdometry::Create(OdometryOptions{});
    auto geo = std::make_unique<GeometricRefinement>(GeometricRefinementOptions{});
    const GeometricRefinement* g = geo.get();
    (*odo)->AddRefinement(std::move(geo));
    OdometryFrame a = Still(textured, 0.0, 10.0), b = Still(rotated, 0.1, 10.0);
    b.cam_prev_from_cam_cur_units.linear() = Eigen::AngleAxisd(-0.5 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    ASSERT_TRUE((*odo)->AddFrame(a).ok());
    ASSERT_TRUE((*odo)->AddFrame(b).ok());
    Result<OdometryResult> r = (*odo)->Finish();
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(g->frames()[1].source, PoseSource::kGeometryRotation) << g->frames()[1].reason;
    const Eigen::AngleAxisd got(r->track.world_from_cam[1].linear());  // prev_from_cur = R^T
    EXPECT_NEAR(got.angle() * 180 / M_PI, 2.0, 0.02);
    EXPECT_NEAR(std::abs(got.axis().y()), 1.0, 1e-3);
  }
  GeometricRefinementOptions bad;
  bad.min_inliers = 3;
  EXPECT_FALSE(bad.Validate().ok());
}

}  // namespace
}  // namespace movedepth
