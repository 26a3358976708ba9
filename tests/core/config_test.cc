#include <gtest/gtest.h>

#include "movedepth/core/config.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

TEST(IntrinsicsYaml, LoadsAndRoundTrips) {
  TempDir dir;
  WriteText(dir / "k.yaml", "fx: 500\nfy: 501.5\ncx: 319.5\ncy: 95.5\nwidth: 640\nheight: 192\n");
  auto k = LoadIntrinsicsYaml(dir / "k.yaml");
  ASSERT_TRUE(k.ok()) << k.status().message();
  EXPECT_DOUBLE_EQ(k->intrinsics.fy, 501.5);
  EXPECT_EQ(k->intrinsics.height, 192);
  EXPECT_DOUBLE_EQ(k->fps, 10.0);
  k->fps = 30;
  ASSERT_TRUE(WriteIntrinsicsYaml(dir / "k2.yaml", *k).ok());
  auto k2 = LoadIntrinsicsYaml(dir / "k2.yaml");
  ASSERT_TRUE(k2.ok()) << k2.status().message();
  EXPECT_DOUBLE_EQ(k2->intrinsics.cx, 319.5);
  EXPECT_DOUBLE_EQ(k2->fps, 30);
}

struct BadCase {
  std::string yaml;
  std::string expect_in_message;
};

TEST(IntrinsicsYaml, ErrorsNameFileAndKey) {
  TempDir dir;
  const std::string base = "fy: 500\ncx: 320\ncy: 96\nwidth: 640\nheight: 192\n";
  const std::vector<BadCase> cases = {
      {base, "key 'fx' is required"},
      {"fx: 500\n" + base + "fxx: 3\n", "unknown key 'fxx'"},
      {"fx: -5\n" + base, "key 'fx' = -5 is out of range"},
      {"fx: abc\n" + base, "key 'fx' = 'abc' is not a number"},
      {"fx: 500\nfy: 500\ncx: 320\ncy: 96\nwidth: 6.5\nheight: 192\n", "key 'width'"},
      {"fx: [500\n", "YAML syntax error"},
      {"- 1\n- 2\n", "top level must be a mapping"},
  };
  for (const BadCase& c : cases) {
    WriteText(dir / "bad.yaml", c.yaml);
    auto k = LoadIntrinsicsYaml(dir / "bad.yaml");
    ASSERT_FALSE(k.ok()) << c.yaml;
    EXPECT_NE(k.status().message().find(dir / "bad.yaml"), std::string::npos) << k.status().message();
    EXPECT_NE(k.status().message().find(c.expect_in_message), std::string::npos)
        << k.status().message();
  }
  auto missing = LoadIntrinsicsYaml(dir / "nope.yaml");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
}

TEST(ReconstructConfig, DefaultsYamlAndRoundTrip) {
  TempDir dir;
  WriteText(dir / "r.yaml", "input:\n  camera: 3\n  on_bad_frame: skip\nthreads: 4\n");
  auto c = LoadReconstructConfig(dir / "r.yaml");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->input.camera, 3);
  EXPECT_EQ(c->input.on_bad_frame, BadFramePolicy::kSkip);
  EXPECT_EQ(c->input.kind, "auto");  // default kept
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
}

TEST(ShippedConfigs, Load) {
  auto c = LoadReconstructConfig(std::string(MOVEDEPTH_SOURCE_DIR) + "/configs/reconstruct.yaml");
  ASSERT_TRUE(c.ok()) << c.status().message();
}

}  // namespace
}  // namespace movedepth
