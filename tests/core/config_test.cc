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

}  // namespace
}  // namespace movedepth
