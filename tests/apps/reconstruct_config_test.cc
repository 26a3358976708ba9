// The reconstruct settings: YAML, command-line overrides and emission from one binding.
#include "movedepth/apps/reconstruct_config.h"

#include <gtest/gtest.h>

#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

TEST(ReconstructConfig, DefaultsYamlAndRoundTrip) {
  TempDir dir;
  WriteText(dir / "r.yaml", "input:\n  camera: 3\n  on_bad_frame: skip\nthreads: 4\n");
  auto c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->input.camera, 3);
  EXPECT_EQ(c->input.on_bad_frame, BadFramePolicy::kSkip);
  EXPECT_EQ(c->input.kind, SourceKind::kAuto);  // default kept
  EXPECT_EQ(c->threads, 4);
  WriteText(dir / "r2.yaml", ReconstructConfigToYaml(*c));
  auto c2 = LoadReconstructConfig(dir / "r2.yaml");
  ASSERT_TRUE(c2.ok()) << c2.status().message();
  EXPECT_EQ(ReconstructConfigToYaml(*c2), ReconstructConfigToYaml(*c));
}

TEST(ReconstructConfig, RejectsUnknownNestedKeyAndBadEnum) {
  TempDir dir;
  WriteText(dir / "r.yaml", "input:\n  camra: 3\n");
  auto c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("unknown key 'input.camra'"), std::string::npos)
      << c.status().message();
  WriteText(dir / "r.yaml", "input:\n  on_bad_frame: ignore\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("'input.on_bad_frame' = 'ignore' is not one of stop | skip"),
            std::string::npos)
      << c.status().message();
  WriteText(dir / "r.yaml", "input:\n  camera: 7\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("'input.camera' = 7 is out of range [0, 3]"),
            std::string::npos);
  WriteText(dir / "r.yaml", "input: 3\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("'input' must be a mapping"), std::string::npos);
  WriteText(dir / "r.yaml", "input:\n  camera: 3\n  camera: 2\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("r.yaml:3: key 'input.camera' is given twice (first on line 2)"),
            std::string::npos)
      << c.status().message();
}

TEST(ShippedConfigs, Load) {
  auto c = LoadReconstructConfig(std::string(MOVEDEPTH_SOURCE_DIR) + "/configs/reconstruct.yaml");
  ASSERT_TRUE(c.ok()) << c.status().message();
}


TEST(ReconstructConfig, CommandLineOverridesUseTheSameRanges) {
  auto c = LoadReconstructConfig("", {{"input.camera", "3", "--camera"}, {"scale.source", "camera_height", "--set"},
                                      {"mapping.voxel_m", "0.2", "--set"},
                                      {"mapping.confidence_weighting", "false", "--set"},
                                      {"adapt.freeze_pose_batch_norm", "true", "--set"},
                                      {"adapt.pose_learning_rate_scale", "0.1", "--set"}});
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->input.camera, 3);
  EXPECT_EQ(c->odometry.scale_source, ScaleSourcePolicy::kCameraHeight);
  EXPECT_DOUBLE_EQ(c->fusion.voxel_m, 0.2);
  EXPECT_FALSE(c->fusion.confidence_weighting);
  EXPECT_TRUE(FusionOptions().confidence_weighting);  // the default the key overrides
  EXPECT_TRUE(c->adapt_options.freeze_pose_batch_norm);
  EXPECT_FALSE(AdaptOptions().freeze_pose_batch_norm);
  EXPECT_DOUBLE_EQ(c->adapt_options.pose_learning_rate_scale, 0.1);
  EXPECT_DOUBLE_EQ(AdaptOptions().pose_learning_rate_scale, 1.0);
  c = LoadReconstructConfig("", {{"input.camera", "-2", "--camera"}});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("--camera: key 'input.camera' = -2 is out of range [0, 3]"), std::string::npos)
      << c.status().message();
  c = LoadReconstructConfig("", {{"threads", "100000", "--threads"}});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("'threads' = 100000 is out of range [1, 1024]"), std::string::npos);
  c = LoadReconstructConfig("", {{"input.camra", "1", "--set"}});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("unknown option 'input.camra'"), std::string::npos);
}

TEST(ReconstructConfig, CrossFieldChecksNameTheFileAndRemovedKeysSayWhy) {
  TempDir dir;
  WriteText(dir / "r.yaml", "mapping:\n  min_depth_m: 50\n  max_depth_m: 40\n");
  auto c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find(dir / "r.yaml"), std::string::npos) << c.status().message();
  WriteText(dir / "r.yaml", "mapping:\n  consistency_window: 1\n  consistency_min_views: 3\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find(dir / "r.yaml"), std::string::npos) << c.status().message();
  EXPECT_NE(c.status().message().find("mapping.consistency_min_views (3) exceeds"), std::string::npos)
      << c.status().message();
  WriteText(dir / "r.yaml", "scale:\n  fallback_ratio: 30\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("'scale.fallback_ratio' was removed"), std::string::npos) << c.status().message();
  // Keys that need another, and values the code cannot use, name their key.
  const std::pair<const char*, const char*> bad[] = {
      {"adapt:\n  wide_sources_below_px: 2\n", "adapt.wide_sources_below_px"},
      {"adapt:\n  pre_pass_max_features: 5\n", "adapt.pre_pass_max_features"},
      {"depth_calibration:\n  local_dead_zone: 0.5\n", "depth_calibration.local_dead_zone"},
      {"depth_calibration:\n  curve: false\n  local_lambda: 0\n", "depth_calibration.curve"},
  };
  for (const auto& [yaml, key] : bad) {
    WriteText(dir / "r.yaml", yaml);
    c = LoadReconstructConfig(dir / "r.yaml");
    ASSERT_FALSE(c.ok()) << yaml;
    EXPECT_NE(c.status().message().find(key), std::string::npos) << c.status().message();
  }
  WriteText(dir / "r.yaml", "adapt:\n  wide_sources: true\n  wide_sources_below_px: 2\n");
  EXPECT_TRUE(LoadReconstructConfig(dir / "r.yaml").ok());
  WriteText(dir / "r.yaml", "# only a comment\n");
  c = LoadReconstructConfig(dir / "r.yaml");
  EXPECT_TRUE(c.ok()) << "every key is optional: " << c.status().message();
}

TEST(ReconstructConfig, EveryKeyIsEmittedAndReadBack) {
  ReconstructConfig c;
  c.odometry.sigma_rotation_rad = 0.0123;
  c.render.flythrough_video.width = 800;
  c.input.on_bad_frame = BadFramePolicy::kSkip;
  TempDir dir;
  WriteText(dir / "e.yaml", ReconstructConfigToYaml(c));
  auto back = LoadReconstructConfig(dir / "e.yaml");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_DOUBLE_EQ(back->odometry.sigma_rotation_rad, 0.0123);
  EXPECT_EQ(back->render.flythrough_video.width, 800);
  EXPECT_EQ(back->input.on_bad_frame, BadFramePolicy::kSkip);
  OptionTable t;
  BindReconstructConfig(&c, &t);
  for (const std::string& key : t.Paths()) {
    const std::string leaf = key.substr(key.find('.') + 1);
    EXPECT_NE(ReconstructConfigToYaml(c).find(leaf + ":"), std::string::npos) << key;
  }
}

}  // namespace
}  // namespace movedepth
