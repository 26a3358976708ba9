// Evaluation: the report's structure on a synthetic drive (dense GT, frame kinds) and on the real
// KITTI drive (velodyne GT through a split), with a randomly initialised lite model: the numbers
// are not the point here, the protocol is. One test scores the shipped model on the sample.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <map>
#include <nlohmann/json.hpp>

#include "movedepth/net/depth_estimator.h"
#include "movedepth/core/depth_metrics.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/synth_layout.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/net/evaluation.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

class EvalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto est = DepthEstimator::Create(BuiltinModelProfile("lite").value(), 2, {2});
    ASSERT_TRUE(est.ok());
    ASSERT_TRUE((*est)->Save(dir_ / "m.ckpt").ok());
  }
  TempDir dir_;
};

TEST_F(EvalTest, SyntheticReportHasAllModesAndGroups) {
  EvalOptions o;
  o.model = dir_ / "m.ckpt";
  o.input = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  o.stride = 7;
  o.progress = false;
  o.command_line = "test";
  auto r = EvaluateDepth(o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  for (const char* m : {"mono", "mvs_fixed", "mvs", "fused"}) {
    for (const char* g : {"all", "cruising", "slow_static", "moving_frames", "moving_pixels"}) {
      const std::string key = std::string(m) + "/" + g;
      ASSERT_TRUE(r->metrics.count(key)) << key;
      EXPECT_GT(r->metrics.at(key).abs_rel, 0.0) << key;
    }
  }
  EXPECT_EQ(r->metrics.at("mono/all").count, 6);  // frames 0, 7, ..., 35
  const nlohmann::json j = nlohmann::json::parse(r->json);
  EXPECT_EQ(j["command"], "test");
  EXPECT_EQ(j["ground_truth"], "dense (camera z)");
  EXPECT_TRUE(j["median_scaling_ratios"]["fused"].contains("median"));
  EXPECT_EQ(j["known_speed_frames"], 0);
  // --known-speed: every frame with a previous one is guided by speed x dt (the sample runs at
  // 10 frames/s), which the per-frame velocity shows.
  o.known_speed = true;
  auto k = EvaluateDepth(o);
  ASSERT_TRUE(k.ok()) << k.status().message();
  const nlohmann::json jk = nlohmann::json::parse(k->json);
  EXPECT_EQ(jk["known_speed_frames"], 5);
  // U's histogram per group: ten fractions that sum to 1, for all pixels and the moving cars.
  for (const char* grp : {"all", "moving_pixels"}) {
    const nlohmann::json& h = jk["uncertainty_histogram"][grp];
    ASSERT_EQ(h["fractions"].size(), 10u) << grp;
    double sum = 0;
    for (const auto& f : h["fractions"]) sum += f.get<double>();
    EXPECT_NEAR(sum, 1.0, 1e-9) << grp;
    EXPECT_GT(h["pixels"].get<double>(), 0) << grp;
    EXPECT_GE(h["mean"].get<double>(), 0);
    EXPECT_LE(h["mean"].get<double>(), 1);
  }
  EXPECT_NE(k->table.find("U (fusion weight of mono), all:"), std::string::npos) << k->table;
  int checked = 0;
  for (const auto& f : jk["per_frame"]) {
    if (f["frame"].get<int>() == 0) continue;
    const double expect = f["speed_mps"].get<double>() * 0.1;
    EXPECT_NEAR(f["velocity"].get<double>(), expect, 0.02 * expect + 1e-6) << f.dump();
    ++checked;
  }
  EXPECT_EQ(checked, 5);
  std::map<int, double> distance;  // frame index -> metres driven, from the synthetic drive's metadata
  {
    std::ifstream in(synth_layout::MetadataPath(o.input));
    const nlohmann::json meta = nlohmann::json::parse(in);
    for (const auto& f : meta.at("per_frame")) distance[f.at("index").get<int>()] = f.at("distance_m").get<double>();
  }
  // --source-gap 3: frame t's source is t-3, so the known-speed velocity covers three frame
  // intervals, and PoseNet's translation is reported per frame.
  o.source_gap = 3;
  auto g = EvaluateDepth(o);
  ASSERT_TRUE(g.ok()) << g.status().message();
  const nlohmann::json jg = nlohmann::json::parse(g->json);
  EXPECT_EQ(jg["source_gap"], 3);
  EXPECT_TRUE(jg["pose_translation"].contains("median"));
  checked = 0;
  for (const auto& f : jg["per_frame"]) {
    if (f["frame"].get<int>() == 0) continue;
    EXPECT_EQ(f["source_gap"], 3);
    EXPECT_GT(f["pose_translation"].get<double>(), 0.0);
    const double mps = f["speed_mps"].get<double>();
    EXPECT_NEAR(f["velocity"].get<double>(), 0.3 * mps, 0.02 * 0.3 * mps + 1e-6) << f.dump();  // 0.3 s, not 0.1
    // PoseNet against the drive's ground-truth poses, pair (t-3, t): the true translation is the
    // three intervals' travel, PoseNet's is its |t| in metres.
    ASSERT_TRUE(f.contains("pose_translation_m")) << f.dump();
    const int idx = f["index"].get<int>();
    const double travel = distance.at(idx) - distance.at(idx - 3);
    EXPECT_NEAR(f["pose_translation_m"]["truth"].get<double>(), travel, 0.05 * travel + 0.01) << f.dump();
    EXPECT_NEAR(f["pose_translation_m"]["posenet"].get<double>(),
                f["pose_translation"].get<double>() * BuiltinModelProfile("lite").value().velocity_ratio, 1e-9);
    // The rotation error is the angle of R_posenet^T R_truth: between |a - b| and a + b of the two
    // rotations' own angles (a wrong composition, e.g. R_posenet R_truth, breaks the lower bound).
    const nlohmann::json& rd = f["pose_rotation_deg"];
    const double a = rd["posenet"].get<double>(), bt = rd["truth"].get<double>(), e = rd["error"].get<double>();
    EXPECT_GE(e, std::abs(a - bt) - 1e-6) << f.dump();
    EXPECT_LE(e, a + bt + 1e-6) << f.dump();
    ++checked;
  }
  EXPECT_EQ(checked, 5);
  EXPECT_NE(g->table.find("source frame t-3"), std::string::npos);
  const nlohmann::json& pv = jg["pose_vs_truth"];
  ASSERT_TRUE(pv.is_object()) << jg.dump();
  EXPECT_EQ(pv["pairs"], 5);
  EXPECT_GT(pv["translation_m"]["truth_mean"].get<double>(), 0.0);
  EXPECT_TRUE(pv["rotation_deg"].contains("error_median"));
  EXPECT_NE(g->table.find("PoseNet vs truth (5 pairs)"), std::string::npos) << g->table;
  // --truth-pose: the cost volume warps with the ground-truth pose and the guidance takes its
  // metres; PoseNet's own figures are those of the run without it, the MVS depth is not.
  o.truth_pose = true;
  auto tp = EvaluateDepth(o);
  ASSERT_TRUE(tp.ok()) << tp.status().message();
  const nlohmann::json jt = nlohmann::json::parse(tp->json);
  EXPECT_EQ(jt["truth_pose_frames"], 5);
  for (size_t n = 0; n < jt["per_frame"].size(); ++n) {
    const nlohmann::json& f = jt["per_frame"][n];
    if (f["frame"].get<int>() == 0) continue;
    EXPECT_NEAR(f["velocity"].get<double>(), f["pose_translation_m"]["truth"].get<double>(), 1e-6) << f.dump();
    EXPECT_NEAR(f["pose_translation"].get<double>(), jg["per_frame"][n]["pose_translation"].get<double>(), 1e-9);
  }
  EXPECT_EQ(tp->metrics.at("mono/all").abs_rel, g->metrics.at("mono/all").abs_rel);
  EXPECT_NE(tp->metrics.at("mvs/all").abs_rel, g->metrics.at("mvs/all").abs_rel);
  // --poses: a trajectory file of the same ground-truth poses warps the cost volume exactly as
  // --truth-pose does; one of another length, or both options, is an error naming the file.
  {
    FrameSourceOptions so;
    so.path = o.input;
    auto src = OpenFrameSource(so);
    ASSERT_TRUE(src.ok()) << src.status().message();
    std::vector<Pose3> truth;
    for (int i = 0; i < (*src)->NumFrames(); ++i) truth.push_back((*src)->GroundTruthWorldFromCam(i).value());
    const std::string path = dir_ / "truth_kitti.txt";
    ASSERT_TRUE(WriteKittiTrajectory(path, truth).ok());
    EvalOptions fo = o;
    fo.cost_volume_poses = path;
    EXPECT_NE(EvaluateDepth(fo).status().message().find("--poses and --truth-pose exclude each other"),
              std::string::npos);
    fo.truth_pose = false;
    fo.two_sided = true;
    EXPECT_NE(EvaluateDepth(fo).status().message().find("--poses and --two-sided exclude each other"),
              std::string::npos);
    fo.two_sided = false;
    auto fp = EvaluateDepth(fo);
    ASSERT_TRUE(fp.ok()) << fp.status().message();
    EXPECT_EQ(nlohmann::json::parse(fp->json)["file_pose_frames"], 5);
    EXPECT_NEAR(fp->metrics.at("mvs/all").abs_rel, tp->metrics.at("mvs/all").abs_rel, 1e-6);
    EXPECT_NEAR(fp->metrics.at("fused/all").abs_rel, tp->metrics.at("fused/all").abs_rel, 1e-6);
    truth.pop_back();
    ASSERT_TRUE(WriteKittiTrajectory(path, truth).ok());
    const std::string m = EvaluateDepth(fo).status().message();
    EXPECT_NE(m.find("truth_kitti.txt: " + std::to_string(truth.size()) + " poses for"), std::string::npos) << m;
  }
  // --wrong-source: the cost volume sees a frame from elsewhere, warped with the true pair's pose;
  // PoseNet and mono are those of the true pair, the MVS depth is not that of --truth-pose.
  o.truth_pose = false;
  o.wrong_source = true;
  auto ws = EvaluateDepth(o);
  ASSERT_TRUE(ws.ok()) << ws.status().message();
  const nlohmann::json jw = nlohmann::json::parse(ws->json);
  EXPECT_EQ(jw["wrong_source"], true);
  for (size_t n = 0; n < jw["per_frame"].size(); ++n) {
    EXPECT_NEAR(jw["per_frame"][n].value("pose_translation", 0.0), jg["per_frame"][n].value("pose_translation", 0.0), 1e-9);
  }
  EXPECT_EQ(ws->metrics.at("mono/all").abs_rel, tp->metrics.at("mono/all").abs_rel);
  EXPECT_NE(ws->metrics.at("mvs/all").abs_rel, tp->metrics.at("mvs/all").abs_rel);
  // --min-baseline 1.0 with --source-gap 3: each source is the nearest earlier frame at least 1 m
  // back (the drive's own distances), or t-3 where none is (the sample slows to a stop).
  o.wrong_source = false;
  o.min_baseline_m = 1.0;
  auto mb = EvaluateDepth(o);
  ASSERT_TRUE(mb.ok()) << mb.status().message();
  const nlohmann::json jm = nlohmann::json::parse(mb->json);
  std::set<int> gaps;
  for (const auto& f : jm["per_frame"]) {
    const int idx = f["index"].get<int>();
    if (idx == 0) continue;
    const int gap = f["source_gap"].get<int>();
    gaps.insert(gap);
    ASSERT_GE(gap, 1);
    ASSERT_LE(gap, std::min(3, idx));
    const double travel = distance.at(idx) - distance.at(idx - gap);
    if (gap < std::min(3, idx)) {
      EXPECT_GE(travel, 1.0 - 0.05) << f.dump();
    }
    if (gap > 1) {
      EXPECT_LT(distance.at(idx) - distance.at(idx - gap + 1), 1.0 + 0.05) << f.dump();
    }
  }
  EXPECT_GT(gaps.size(), 1u) << jm["per_frame"].dump();  // the selection varies along the drive
  {  // A drive without speeds (its oxts folder removed) cannot choose by distance.
    const std::filesystem::path root = std::filesystem::path(dir_ / "nospeed");  // the drive and its calibration
    const std::filesystem::path drive = root / "synth_sync";
    std::filesystem::copy(std::filesystem::path(o.input).parent_path(), root, std::filesystem::copy_options::recursive);
    std::filesystem::remove_all(drive / "oxts");
    EvalOptions ns = o;
    ns.input = drive.string();
    auto no_speed = EvaluateDepth(ns);
    ASSERT_FALSE(no_speed.ok());
    EXPECT_NE(no_speed.status().message().find("--min-baseline needs the frames' speed"), std::string::npos)
        << no_speed.status().message();
  }
  // --two-sided: frames t - 3 and t + 3, where the drive has both.
  o.min_baseline_m = 0;
  o.two_sided = true;
  auto ts = EvaluateDepth(o);
  ASSERT_TRUE(ts.ok()) << ts.status().message();
  int both_sides = 0;
  for (const auto& f : jm["per_frame"]) {
    const int idx = f["index"].get<int>();
    if (idx > 0 && distance.count(idx + 3)) ++both_sides;
  }
  EXPECT_GT(both_sides, 2);
  EXPECT_EQ(nlohmann::json::parse(ts->json)["two_sided_frames"], both_sides);
  EXPECT_EQ(ts->metrics.at("mono/all").abs_rel, g->metrics.at("mono/all").abs_rel);
  EXPECT_NE(ts->metrics.at("mvs/all").abs_rel, g->metrics.at("mvs/all").abs_rel);
}

// The shipped model's multi-view branch (trained on dense synthetic depth, session 29) beats its
// monocular depth on the sample, which no training saw, and reads its source frame: with a frame
// from elsewhere the fused depth gets worse. Measured (every 2nd frame): fused 0.1747, mono 0.2096,
// wrong source 0.1864; the model shipped before gave fused 0.2086 against mono 0.2096.
TEST(EvalShipped, MultiViewBeatsMonoOnTheSampleAndReadsItsSource) {
  EvalOptions o;
  o.model = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/model_lite.ckpt";
  o.input = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  o.stride = 2;
  o.progress = false;
  auto r = EvaluateDepth(o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  const double mono = r->metrics.at("mono/all").abs_rel, fused = r->metrics.at("fused/all").abs_rel;
  EXPECT_LE(fused, 0.9 * mono) << r->table;
  EXPECT_LE(r->metrics.at("fused/slow_static").abs_rel, r->metrics.at("mono/slow_static").abs_rel) << r->table;
  o.wrong_source = true;
  auto w = EvaluateDepth(o);
  ASSERT_TRUE(w.ok()) << w.status().message();
  EXPECT_GE(w->metrics.at("fused/all").abs_rel, 1.03 * fused) << w->table;
}

TEST_F(EvalTest, RealKittiThroughASplit) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  WriteText(dir_ / "split.txt",
            "2011_09_26/2011_09_26_drive_0013_sync 5 l\n2011_09_26/2011_09_26_drive_0013_sync 90 l\n");
  EvalOptions o;
  o.model = dir_ / "m.ckpt";
  o.input = testing::KittiDriveDir();
  o.split = dir_ / "split.txt";
  o.progress = false;
  auto r = EvaluateDepth(o);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->metrics.at("fused/all").count, 2);
  EXPECT_EQ(r->metrics.count("fused/cruising"), 0u);  // no frame kinds on real data
  const nlohmann::json j = nlohmann::json::parse(r->json);
  EXPECT_EQ(j["ground_truth"], "velodyne, lidar_forward");
  EXPECT_EQ(j["crop"], "garg");
  WriteText(dir_ / "bad.txt", "2011_09_26/2011_09_26_drive_0013_sync 500 l\n");
  o.split = dir_ / "bad.txt";
  auto bad = EvaluateDepth(o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("frame 500"), std::string::npos);
}

}  // namespace
}  // namespace movedepth
