// Map accuracy against reference points (mapping/map_metrics.h).
#include "movedepth/mapping/map_metrics.h"

#include <gtest/gtest.h>

namespace movedepth {
namespace {

std::vector<Eigen::Vector3f> Plane(float y, float step, float extent) {
  std::vector<Eigen::Vector3f> p;
  for (float x = 0; x <= extent; x += step)
    for (float z = 0; z <= extent; z += step) p.emplace_back(x, y, z);
  return p;
}

TEST(MapAccuracy, ShiftedPlaneGivesItsOffsetAndTheFractionsFollow) {
  const std::vector<Eigen::Vector3f> ref = Plane(0.0f, 0.05f, 10.0f);
  std::vector<Eigen::Vector3f> map = Plane(0.3f, 0.1f, 5.0f);  // 0.3 m off, covers a quarter
  Result<MapAccuracy> a = ComputeMapAccuracy(map, ref);
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_NEAR(a->median_m, 0.3, 1e-4);
  EXPECT_NEAR(a->mean_m, 0.3, 1e-4);
  ASSERT_EQ(a->precision.size(), 2u);
  EXPECT_DOUBLE_EQ(a->precision[0], 0.0);  // nothing within 0.2 m
  EXPECT_DOUBLE_EQ(a->precision[1], 1.0);  // everything within 0.5 m
  EXPECT_DOUBLE_EQ(a->completeness[0], 0.0);
  // The map covers 5 x 5 of the 10 x 10 m reference, plus a border of sqrt(0.5^2 - 0.3^2) = 0.4 m.
  EXPECT_NEAR(a->completeness[1], 5.4 * 5.4 / 100, 0.01);
  // Thinning keeps the statistics.
  MapAccuracyOptions thin;
  thin.max_map_points = 100;
  Result<MapAccuracy> t = ComputeMapAccuracy(map, ref, thin);
  ASSERT_TRUE(t.ok());
  EXPECT_LE(t->map_points, 100u);
  EXPECT_NEAR(t->median_m, 0.3, 1e-4);
  EXPECT_FALSE(ComputeMapAccuracy({}, ref).ok());
  MapAccuracyOptions bad;
  bad.thresholds_m = {0.0};
  EXPECT_FALSE(ComputeMapAccuracy(map, ref, bad).ok());
}

}  // namespace
}  // namespace movedepth
