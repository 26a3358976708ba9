// The torch-free inference API, checkpoints and profiles.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "movedepth/net/depth_estimator.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

std::string Sample(int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "%010d.png", i);
  return std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync/image_02/data/" + name;
}

Intrinsics SampleK(int w, int h) { return Intrinsics{0.58 * 640, 1.92 * 192, 319.5, 95.5, 640, 192}.Resized(w, h); }

bool AllFinitePositive(const cv::Mat& m) {
  return cv::checkRange(m, true, nullptr, 1e-9, 1e9);
}

std::unique_ptr<DepthEstimator> Lite(uint64_t seed = 3) {
  auto e = DepthEstimator::Create(BuiltinModelProfile("lite").value(), seed, {2});
  EXPECT_TRUE(e.ok()) << e.status().message();
  return std::move(e).value();
}

std::unique_ptr<DepthEstimator> Load(const std::string& path) {
  auto e = DepthEstimator::Load(path, {2});
  EXPECT_TRUE(e.ok()) << e.status().message();
  return std::move(e).value();
}

TEST(Estimator, AnyInputSizeGivesOutputsAtThatSize) {
  auto est = Lite();
  for (const cv::Size size : {cv::Size(640, 192), cv::Size(517, 173)}) {
    cv::Mat prev = cv::imread(Sample(3)), cur = cv::imread(Sample(4));
    ASSERT_FALSE(cur.empty());
    cv::resize(prev, prev, size);
    cv::resize(cur, cur, size);
    auto r = est->Estimate(&prev, cur, SampleK(size.width, size.height));
    ASSERT_TRUE(r.ok()) << r.status().message();
    for (const cv::Mat* m : {&r->depth_mono, &r->depth_mvs, &r->depth_fused}) {
      EXPECT_EQ(m->size(), size);
      EXPECT_EQ(m->type(), CV_32F);
      EXPECT_TRUE(AllFinitePositive(*m));
    }
    EXPECT_EQ(r->uncertainty.size(), size);
    double lo, hi;
    cv::minMaxLoc(r->uncertainty, &lo, &hi);
    EXPECT_GE(lo, 0.0);
    EXPECT_LE(hi, 1.0);
    EXPECT_FALSE(r->static_fallback);
  }
  cv::Mat cur = cv::imread(Sample(4));
  EXPECT_FALSE(est->Estimate(nullptr, cur, SampleK(320, 96)).ok());  // intrinsics for another size
}

TEST(Estimator, FirstFrameFallsBackToTheMonocularPrior) {
  auto est = Lite();
  const cv::Mat cur = cv::imread(Sample(0));
  auto r = est->Estimate(nullptr, cur, SampleK(640, 192));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(r->static_fallback);
  EXPECT_TRUE(r->cam_prev_from_cam_cur.isApprox(Pose3::Identity()));
  EXPECT_EQ(r->range_half_width, 0.0);
  EXPECT_EQ(r->velocity, 0.0);
  EXPECT_TRUE(AllFinitePositive(r->depth_mvs));
}

// reconstruct's geometry.cost_volume: the cost volume can warp with a pose given from outside.
// The shipped model on sample frames 3 -> 4 and its plain estimate.
struct ShippedPair {
  std::unique_ptr<DepthEstimator> est;
  cv::Mat prev, cur;
  Intrinsics k;
  Result<DepthEstimate> base = Internal("not estimated");
  void Init() {
    est = Load(std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/model_lite.ckpt");
    prev = cv::imread(Sample(3));
    cur = cv::imread(Sample(4));
    ASSERT_FALSE(cur.empty());
    k = SampleK(cur.cols, cur.rows);
    base = est->Estimate(&prev, cur, k);
    ASSERT_TRUE(base.ok()) << base.status().message();
  }
};

// PoseNet's own pose given back changes nothing; another pose changes the multi-view depth but
// neither the monocular depth nor the pose reported (PoseNet's).
TEST(Estimator, CostVolumePoseOverride) {
  ShippedPair s;
  ASSERT_NO_FATAL_FAILURE(s.Init());
  auto& [est, prev, cur, k, base] = s;
  EstimateOptions same;
  same.cost_volume_prev_from_cur = base->cam_prev_from_cam_cur;
  auto again = est->Estimate(&prev, cur, k, same);
  ASSERT_TRUE(again.ok()) << again.status().message();
  EXPECT_LT(cv::norm(again->depth_mvs, base->depth_mvs, cv::NORM_INF), 1e-3 * cv::norm(base->depth_mvs, cv::NORM_INF));
  EstimateOptions turned;
  Pose3 other = base->cam_prev_from_cam_cur;
  other.linear() = Eigen::AngleAxisd(5.0 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix() * other.linear();
  turned.cost_volume_prev_from_cur = other;
  auto moved = est->Estimate(&prev, cur, k, turned);
  ASSERT_TRUE(moved.ok()) << moved.status().message();
  // It reaches the cost volume. How little it moves the depth is the multi-view branch's own
  // weakness (issue: it mostly returns its monocular prior): 0.73 % mean change for 5 degrees.
  EXPECT_GT(cv::norm(moved->depth_mvs, base->depth_mvs, cv::NORM_L1) / cv::norm(base->depth_mvs, cv::NORM_L1), 0.002);
  EXPECT_EQ(cv::norm(moved->depth_mono, base->depth_mono, cv::NORM_INF), 0.0);
  EXPECT_TRUE(moved->cam_prev_from_cam_cur.isApprox(base->cam_prev_from_cam_cur, 1e-6));
  // The first frame has no pair: the override is ignored, the static fall-back stays.
  auto first = est->Estimate(nullptr, cur, k, turned);
  ASSERT_TRUE(first.ok());
  EXPECT_TRUE(first->static_fallback);
  EXPECT_TRUE(first->cam_prev_from_cam_cur.isApprox(Pose3::Identity()));
}

// Two-sided cost volume: the mean of two sources' correlations. With the later frame equal to the
// earlier one and the same pose it is the one-sided volume (same depth); with the true later frame
// the MVS depth changes and mono does not. A later frame of another size is an error.
TEST(Estimator, TwoSidedCostVolume) {
  ShippedPair s;
  ASSERT_NO_FATAL_FAILURE(s.Init());
  auto& [est, prev, cur, k, base] = s;
  const cv::Mat next = cv::imread(Sample(5));
  ASSERT_FALSE(next.empty());
  EstimateOptions one;
  one.cost_volume_prev_from_cur = base->cam_prev_from_cam_cur;
  auto one_sided = est->Estimate(&prev, cur, k, one);
  ASSERT_TRUE(one_sided.ok());
  EstimateOptions mirror = one;
  mirror.next = &prev;
  mirror.cost_volume_next_from_cur = base->cam_prev_from_cam_cur;
  auto same = est->Estimate(&prev, cur, k, mirror);
  ASSERT_TRUE(same.ok()) << same.status().message();
  EXPECT_LT(cv::norm(same->depth_mvs, one_sided->depth_mvs, cv::NORM_INF), 1e-3 * cv::norm(one_sided->depth_mvs, cv::NORM_INF));
  EstimateOptions two;
  two.next = &next;
  auto both = est->Estimate(&prev, cur, k, two);
  ASSERT_TRUE(both.ok()) << both.status().message();
  EXPECT_GT(cv::norm(both->depth_mvs, base->depth_mvs, cv::NORM_L1), 1e-4 * cv::norm(base->depth_mvs, cv::NORM_L1));
  EXPECT_EQ(cv::norm(both->depth_mono, base->depth_mono, cv::NORM_INF), 0.0);
  EXPECT_TRUE(both->cam_prev_from_cam_cur.isApprox(base->cam_prev_from_cam_cur, 1e-6));
  cv::Mat small;
  cv::resize(next, small, cv::Size(next.cols / 2, next.rows / 2));
  two.next = &small;
  auto bad = est->Estimate(&prev, cur, k, two);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("next and current frames differ"), std::string::npos) << bad.status().message();
}

// In a video the previous frame's multi-view features come from the call before; the result is
// bit for bit the one a fresh estimator gives, and nothing is reused for any other source.
TEST(Estimator, VideoReusesThePreviousFramesFeaturesWithTheSameResult) {
  auto video = Lite(7), fresh = Lite(7);
  const cv::Mat f3 = cv::imread(Sample(3)), f4 = cv::imread(Sample(4)), f5 = cv::imread(Sample(5)),
                f9 = cv::imread(Sample(9));
  const Intrinsics k = SampleK(640, 192);
  ASSERT_TRUE(video->Estimate(&f3, f4, k).ok());
  EXPECT_EQ(video->reused_source_features(), 0);
  const cv::Mat f4_copy = f4.clone();  // another buffer, the same pixels
  auto a = video->Estimate(&f4_copy, f5, k);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(video->reused_source_features(), 1);
  auto b = fresh->Estimate(&f4, f5, k);
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(fresh->reused_source_features(), 0);
  EXPECT_EQ(cv::norm(a->depth_mvs, b->depth_mvs, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a->depth_fused, b->depth_fused, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a->uncertainty, b->uncertainty, cv::NORM_INF), 0.0);
  // Not the last frame: computed afresh.
  ASSERT_TRUE(video->Estimate(&f3, f9, k).ok());
  EXPECT_EQ(video->reused_source_features(), 1);
  // The last frame as PoseNet's previous frame but another image as the cost volume's source.
  EstimateOptions wrong;
  wrong.cost_volume_source = &f3;
  auto w = video->Estimate(&f9, f5, k, wrong);
  ASSERT_TRUE(w.ok());
  EXPECT_EQ(video->reused_source_features(), 1);
  EstimateOptions same;
  same.cost_volume_source = &f3;
  auto w_fresh = fresh->Estimate(&f9, f5, k, same);
  ASSERT_TRUE(w_fresh.ok());
  EXPECT_EQ(cv::norm(w->depth_mvs, w_fresh->depth_mvs, cv::NORM_INF), 0.0);
}

// Test-time mirroring with a given cost-volume pose is mirror-equivariant by construction: on the
// mirrored frames (mirrored intrinsics, mirrored pose) it gives the mirror image of what it gives
// on the frames themselves. That holds only if the inner mirrored pass flips the frames, the
// intrinsics, the pose and the result back, and if the two blend weights mirror into each other.
// (Without a given pose both passes take PoseNet's on the frames they were given, and PoseNet is
// not mirror-equivariant.) Pose and velocity stay the plain pass's; the depth moves.
TEST(Estimator, FlipAverageIsMirrorEquivariant) {
  ShippedPair s;
  ASSERT_NO_FATAL_FAILURE(s.Init());
  auto& [est, prev, cur, k_centred, base] = s;
  // The sample's principal point is the image centre, where mirroring does not move it: off-centre
  // intrinsics make a pass that forgets to mirror them fail the test.
  Intrinsics k = k_centred;
  k.cx = 0.42 * k.width;
  ASSERT_NE(FlippedIntrinsics(k, ProfileIntrinsicsRule(est->profile())).cx, k.cx);
  auto plain = est->Estimate(&prev, cur, k);
  ASSERT_TRUE(plain.ok()) << plain.status().message();
  // A pose with yaw and a sideways step, so that mirroring it matters.
  Pose3 prev_from_cur = plain->cam_prev_from_cam_cur;
  prev_from_cur.linear() = Eigen::AngleAxisd(5.0 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  prev_from_cur.translation() += Eigen::Vector3d(0.3, 0, 0) * prev_from_cur.translation().norm();
  Eigen::Matrix4d s4 = Eigen::Matrix4d::Identity();
  s4(0, 0) = -1;
  EstimateOptions posed;
  posed.flip_average = true;
  posed.cost_volume_prev_from_cur = prev_from_cur;
  EstimateOptions m_posed = posed;
  m_posed.cost_volume_prev_from_cur = Pose3(s4 * prev_from_cur.matrix() * s4);
  auto posed_avg = est->Estimate(&prev, cur, k, posed);
  ASSERT_TRUE(posed_avg.ok()) << posed_avg.status().message();
  cv::Mat m_prev, m_cur;
  cv::flip(prev, m_prev, 1);
  cv::flip(cur, m_cur, 1);
  const Intrinsics mk = FlippedIntrinsics(k, ProfileIntrinsicsRule(est->profile()));
  auto m_avg = est->Estimate(&m_prev, m_cur, mk, m_posed);
  ASSERT_TRUE(m_avg.ok()) << m_avg.status().message();
  for (auto [a, b] : {std::pair{&posed_avg->depth_mono, &m_avg->depth_mono}, {&posed_avg->depth_mvs, &m_avg->depth_mvs},
                      {&posed_avg->depth_fused, &m_avg->depth_fused},
                      {&posed_avg->uncertainty, &m_avg->uncertainty}}) {
    cv::Mat back;
    cv::flip(*b, back, 1);
    EXPECT_LT(cv::norm(*a, back, cv::NORM_INF), 1e-4 * std::max(1.0, cv::norm(*a, cv::NORM_INF)));
  }
  EstimateOptions flip;
  flip.flip_average = true;
  auto avg = est->Estimate(&prev, cur, k, flip);
  ASSERT_TRUE(avg.ok()) << avg.status().message();
  EXPECT_TRUE(avg->cam_prev_from_cam_cur.isApprox(plain->cam_prev_from_cam_cur, 1e-9));
  EXPECT_EQ(avg->velocity, plain->velocity);
  const DepthEstimate& p = *plain;
  const double change = cv::norm(avg->depth_fused, p.depth_fused, cv::NORM_L1) / cv::norm(p.depth_fused, cv::NORM_L1);
  EXPECT_GT(change, 1e-3);  // the mirrored pass is not the plain one
  EXPECT_LT(change, 0.1);   // but it sees the same scene
  // The rightmost column is the plain pass's alone, the leftmost the mirrored pass's.
  const int last = cur.cols - 1;
  EXPECT_LT(cv::norm(avg->depth_fused.col(last), p.depth_fused.col(last), cv::NORM_INF), 1e-4);
  EXPECT_GT(cv::norm(avg->depth_fused.col(0), p.depth_fused.col(0), cv::NORM_INF), 1e-3);
}

// In a video both passes reuse their own previous features, and the result is the fresh one's.
TEST(Estimator, FlipAverageInAVideoMatchesAFreshEstimator) {
  auto video = Lite(7), fresh = Lite(7);
  const cv::Mat f3 = cv::imread(Sample(3)), f4 = cv::imread(Sample(4)), f5 = cv::imread(Sample(5));
  const Intrinsics k = SampleK(640, 192);
  EstimateOptions flip;
  flip.flip_average = true;
  ASSERT_TRUE(video->Estimate(&f3, f4, k, flip).ok());
  auto a = video->Estimate(&f4, f5, k, flip);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(video->reused_source_features(), 2);
  auto b = fresh->Estimate(&f4, f5, k, flip);
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(cv::norm(a->depth_fused, b->depth_fused, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a->uncertainty, b->uncertainty, cv::NORM_INF), 0.0);
  // A plain call after that still reuses the plain pass's features.
  ASSERT_TRUE(video->Estimate(&f5, f4, k).ok());
  EXPECT_EQ(video->reused_source_features(), 3);
}

TEST(Estimator, CheckpointRoundTripAndMismatchErrors) {
  TempDir dir;
  auto est = Lite(5);
  ASSERT_TRUE(est->Save(dir / "m.ckpt").ok());
  ASSERT_TRUE(est->Save(dir / "m16.ckpt", true).ok());
  auto back = DepthEstimator::Load(dir / "m.ckpt", {2}, "lite");
  ASSERT_TRUE(back.ok()) << back.status().message();
  auto half = DepthEstimator::Load(dir / "m16.ckpt", {2});
  ASSERT_TRUE(half.ok()) << half.status().message();
  const cv::Mat prev = cv::imread(Sample(5)), cur = cv::imread(Sample(6));
  auto a = est->Estimate(&prev, cur, SampleK(640, 192));
  auto b = (*back)->Estimate(&prev, cur, SampleK(640, 192));
  auto c = (*half)->Estimate(&prev, cur, SampleK(640, 192));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(cv::norm(a->depth_fused, b->depth_fused, cv::NORM_INF), 0.0);
  EXPECT_LT(cv::norm(a->depth_mono, c->depth_mono, cv::NORM_INF | cv::NORM_RELATIVE), 0.05);
  const auto bytes = std::filesystem::file_size(dir / "m16.ckpt");
  std::printf("lite: %lld parameters, fp16 checkpoint %.2f MB, fp32 %.2f MB\n",
              static_cast<long long>(est->num_parameters()), bytes / 1e6,
              std::filesystem::file_size(dir / "m.ckpt") / 1e6);
  EXPECT_LE(bytes, 20u * 1000 * 1000);

  auto wrong = DepthEstimator::Load(dir / "m.ckpt", {2}, "paper");
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("model profile is 'lite' but 'paper' was asked for"), std::string::npos)
      << wrong.status().message();
  WriteText(dir / "junk.ckpt", "not a checkpoint");
  auto junk = DepthEstimator::Load(dir / "junk.ckpt");
  ASSERT_FALSE(junk.ok());
  EXPECT_NE(junk.status().message().find("junk.ckpt: not a movedepth checkpoint"), std::string::npos);
  EXPECT_EQ(DepthEstimator::Load(dir / "none.ckpt").status().code(), StatusCode::kNotFound);
}

TEST(Estimator, ImportOfficialNamesTheMissingFile) {
  TempDir dir;
  auto r = DepthEstimator::ImportOfficial(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("mono_encoder.pth: official checkpoint file is missing"), std::string::npos);
}

TEST(Profiles, ShippedAndBad) {
  for (const char* name : {"official", "paper", "lite"}) {
    auto p = LoadModelProfile(std::string(MOVEDEPTH_SOURCE_DIR) + "/configs/model_" + name + ".yaml");
    ASSERT_TRUE(p.ok()) << p.status().message();
    EXPECT_EQ(p->name, name);
  }
  TempDir dir;
  WriteText(dir / "p.yaml", "base: paper\nnum_bins: 12\n");
  auto bad = LoadModelProfile(dir / "p.yaml");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("'num_bins' must be a multiple of 8"), std::string::npos);
  WriteText(dir / "p.yaml", "base: paper\nwidth: 300\n");
  EXPECT_FALSE(LoadModelProfile(dir / "p.yaml").ok());
  WriteText(dir / "p.yaml", "base: fancy\n");
  EXPECT_FALSE(LoadModelProfile(dir / "p.yaml").ok());
}

}  // namespace
}  // namespace movedepth
