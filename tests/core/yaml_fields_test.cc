// YamlFields (typed, range-checked YAML access) and OptionTable (one binding per option).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "movedepth/core/option_table.h"
#include "movedepth/core/yaml_fields.h"
#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

TEST(YamlFields, TypesRangesRequiredAndUnknownKeys) {
  YamlFields f(YAML::Load("a: 2.5\nb: 7\nc: true\nd: x\ne: {f: 1}\nl: [{g: 1}, 3]\n"), "t.yaml");
  double a = 0;
  int b = 0;
  bool c = false;
  std::string d;
  EXPECT_TRUE(f.Double("a", &a, 0, 10).ok());
  EXPECT_DOUBLE_EQ(a, 2.5);
  Status s = f.Int("b", &b, 0, 5);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "t.yaml: key 'b' = 7 is out of range [0, 5]");
  EXPECT_EQ(b, 0) << "a rejected value leaves the field unchanged";
  EXPECT_TRUE(f.Bool("c", &c).ok());
  EXPECT_TRUE(c);
  s = f.String("d", &d, {"y", "z"});
  EXPECT_NE(s.message().find("'d' = 'x' is not one of y | z"), std::string::npos) << s.message();
  s = f.Double("missing", &a, 0, 1, true);
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("'missing' is required"), std::string::npos);
  Result<YamlFields> e = f.Child("e");
  ASSERT_TRUE(e.ok());
  int ef = 0;
  EXPECT_TRUE(e->Int("f", &ef, 0, 3).ok());
  EXPECT_TRUE(e->CheckNoUnknownKeys().ok());
  EXPECT_EQ(e->Path("f"), "e.f");
  Result<std::vector<YamlFields>> l = f.List("l");
  ASSERT_FALSE(l.ok());
  EXPECT_NE(l.status().message().find("'l[1]' must be a mapping"), std::string::npos);
  s = f.CheckNoUnknownKeys();  // every key was asked for
  EXPECT_TRUE(s.ok()) << s.message();
  YamlFields g(YAML::Load("x: 1\nx_typo: 2\n"), "g.yaml");
  int x = 0;
  EXPECT_TRUE(g.Int("x", &x, 0, 9).ok());
  EXPECT_EQ(g.CheckNoUnknownKeys().message(), "g.yaml: unknown key 'x_typo'");
  EXPECT_FALSE(YamlFields(YAML::Load("n: abc"), "h").Int("n", &x, 0, 9).ok());
}

TEST(YamlFields, FileErrorsNameTheLine) {
  TempDir dir;
  WriteText(dir / "bad.yaml", "a: 1\nb: [1, 2\n");
  Result<YAML::Node> r = LoadYamlFile(dir / "bad.yaml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kParseError);
  EXPECT_NE(r.status().message().find("bad.yaml:"), std::string::npos);
  EXPECT_EQ(LoadYamlFile(dir / "none.yaml").status().code(), StatusCode::kNotFound);
}

enum class Color { kRed, kGreen };

struct Opts {
  double speed = 1.5;
  int n = 3;
  bool on = true;
  std::string name = "a";
  Color color = Color::kRed;
};

void Bind(Opts* o, OptionTable* t) {
  t->AddDouble("motion.speed", &o->speed, 0, 10, "m/s");
  t->AddInt("motion.n", &o->n, 1, 5);
  t->AddBool("on", &o->on);
  t->AddString("name", &o->name, {"a", "b"});
  t->AddEnum("look.color", &o->color, {{"red", Color::kRed}, {"green", Color::kGreen}});
  t->AddRemoved("motion.old", "use motion.speed");
}

TEST(OptionTable, OneBindingForYamlOverridesAndEmission) {
  Opts o;
  OptionTable t;
  Bind(&o, &t);
  TempDir dir;
  WriteText(dir / "o.yaml", "motion:\n  speed: 4\nlook:\n  color: green\n");
  ASSERT_TRUE(t.LoadFile(dir / "o.yaml").ok());
  EXPECT_DOUBLE_EQ(o.speed, 4);
  EXPECT_EQ(o.color, Color::kGreen);
  EXPECT_EQ(o.n, 3);
  ASSERT_TRUE(t.Set("motion.n", "5", "--n").ok());
  EXPECT_EQ(o.n, 5);
  Status s = t.Set("motion.n", "6", "--n");
  EXPECT_EQ(s.message(), "--n: key 'motion.n' = 6 is out of range [1, 5]");
  EXPECT_FALSE(t.Set("on", "maybe", "--on").ok());
  EXPECT_NE(t.Set("motion.old", "1", "--set").message().find("was removed: use motion.speed"), std::string::npos);
  EXPECT_NE(t.Set("nope", "1", "--set").message().find("unknown option 'nope'"), std::string::npos);
  EXPECT_EQ(t.Paths(), (std::vector<std::string>{"motion.speed", "motion.n", "on", "name", "look.color"}));
  // Emission reads back to the same values.
  WriteText(dir / "e.yaml", t.ToYaml());
  Opts back;
  OptionTable tb;
  Bind(&back, &tb);
  ASSERT_TRUE(tb.LoadFile(dir / "e.yaml").ok()) << t.ToYaml();
  EXPECT_DOUBLE_EQ(back.speed, 4);
  EXPECT_EQ(back.n, 5);
  EXPECT_EQ(back.color, Color::kGreen);
  EXPECT_EQ(tb.ToYaml(), t.ToYaml());
}

TEST(OptionTable, UnknownAndRemovedKeysInFilesAndEmptyFiles) {
  Opts o;
  OptionTable t;
  Bind(&o, &t);
  TempDir dir;
  WriteText(dir / "u.yaml", "motion:\n  sped: 4\n");
  EXPECT_EQ(t.LoadFile(dir / "u.yaml").message(), dir / "u.yaml" + ": unknown key 'motion.sped'");
  WriteText(dir / "r.yaml", "motion:\n  old: 4\n");
  EXPECT_NE(t.LoadFile(dir / "r.yaml").message().find("'motion.old' was removed"), std::string::npos);
  WriteText(dir / "empty.yaml", "# nothing set\n");
  EXPECT_TRUE(t.LoadFile(dir / "empty.yaml").ok());
  WriteText(dir / "list.yaml", "- 1\n- 2\n");
  EXPECT_FALSE(t.LoadFile(dir / "list.yaml").ok());
  EXPECT_EQ(t.LoadFile(dir / "absent.yaml").code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace movedepth

namespace movedepth {
namespace {

// Found by tests/fuzz (yaml_config): a complex key ("? [a, b]") threw YAML::BadConversion out of
// the unknown-key check.
TEST(YamlFields, ComplexKeyIsAnError) {
  testing::TempDir dir;
  testing::WriteText(dir / "c.yaml", "steps: 3\n? [a, b]\n: 4\n");
  Result<YAML::Node> root = LoadYamlFile(dir / "c.yaml");
  ASSERT_TRUE(root.ok()) << root.status().message();
  YamlFields f(*root, dir / "c.yaml");
  int steps = 0;
  ASSERT_TRUE(f.Int("steps", &steps, 0, 10).ok());
  const Status s = f.CheckNoUnknownKeys();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("c.yaml:2: a key is not a plain name"), std::string::npos) << s.message();
}

// configs/reconstruct.yaml itself carried scale.depth_scale twice (sessions 7-9); yaml-cpp kept
// both and a lookup read one of them, silently.
TEST(YamlFields, RepeatedKeyIsAnErrorNamingBothLines) {
  testing::TempDir dir;
  testing::WriteText(dir / "d.yaml", "steps: 3\nscale:\n  depth: 1\n  other: 2\n  depth: 5\n");
  Result<YAML::Node> root = LoadYamlFile(dir / "d.yaml");
  ASSERT_TRUE(root.ok()) << root.status().message();
  YamlFields top(*root, dir / "d.yaml");
  int steps = 0;
  ASSERT_TRUE(top.Int("steps", &steps, 0, 10).ok());
  Result<YamlFields> scale = top.Child("scale");
  ASSERT_TRUE(scale.ok());
  int depth = 0, other = 0;
  ASSERT_TRUE(scale->Int("depth", &depth, 0, 10).ok());
  ASSERT_TRUE(scale->Int("other", &other, 0, 10).ok());
  EXPECT_TRUE(top.CheckNoUnknownKeys().ok());
  const Status s = scale->CheckNoUnknownKeys();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("d.yaml:5: key 'scale.depth' is given twice (first on line 3)"), std::string::npos)
      << s.message();
  // A repeated section too.
  testing::WriteText(dir / "e.yaml", "steps: 3\nsteps: 4\n");
  root = LoadYamlFile(dir / "e.yaml");
  ASSERT_TRUE(root.ok());
  YamlFields e(*root, dir / "e.yaml");
  ASSERT_TRUE(e.Int("steps", &steps, 0, 10).ok());
  EXPECT_NE(e.CheckNoUnknownKeys().message().find("e.yaml:2: key 'steps' is given twice (first on line 1)"),
            std::string::npos);
}

}  // namespace
}  // namespace movedepth
