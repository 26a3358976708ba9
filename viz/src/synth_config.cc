#include "movedepth/core/yaml_fields.h"
#include "movedepth/viz/synthetic_world.h"

namespace movedepth {

Status ValidateSynthConfig(const SynthConfig& c, const std::string& where) {
  auto bad = [&](const std::string& key, const std::string& why) {
    return InvalidArgument(where + ": key '" + key + "' " + why);
  };
  if (c.width < 32 || c.height < 32 || c.width > 8192 || c.height > 8192) {
    return bad("width/height", "must be within 32..8192 pixels");
  }
  if (c.speed_profile.empty()) return bad("speed_profile", "needs at least one phase");
  double total = 0;
  for (size_t i = 0; i < c.speed_profile.size(); ++i) {
    const SpeedPhase& p = c.speed_profile[i];
    const std::string k = "speed_profile[" + std::to_string(i) + "]";
    if (!(p.speed_mps >= 0 && p.speed_mps <= 40)) return bad(k + ".speed_mps", "must be within 0..40 m/s");
    if (!(p.ramp_s >= 0 && p.hold_s >= 0)) return bad(k, "ramp_s and hold_s must be >= 0");
    total += p.ramp_s + p.hold_s;
  }
  if (!(total > 0)) return bad("speed_profile", "has zero total duration");
  if (!(c.curve_min_deg >= 0 && c.curve_min_deg <= c.curve_max_deg && c.curve_max_deg <= 180)) {
    return bad("world.curve_min_deg/curve_max_deg", "must satisfy 0 <= min <= max <= 180");
  }
  for (size_t i = 0; i < c.lane_changes.size(); ++i) {
    if (!(c.lane_changes[i].length_m > 0)) {
      return bad("lane_changes[" + std::to_string(i) + "].length_m", "must be > 0");
    }
  }
  return Status::Ok();
}

Result<SynthConfig> LoadSynthConfig(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  YamlFields f(root, path);
  SynthConfig c;
  MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields cam, f.Child("camera"));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Int("width", &c.width, 32, 8192));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Int("height", &c.height, 32, 8192));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Double("fx_norm", &c.fx_norm, 0.05, 10));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Double("fy_norm", &c.fy_norm, 0.05, 10));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Double("fps", &c.fps, 0.1, 1000));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Double("height_m", &c.camera_height_m, 0.2, 10));
  MOVEDEPTH_RETURN_IF_ERROR(cam.Double("lane_offset_m", &c.lane_offset_m, -10, 10));
  MOVEDEPTH_RETURN_IF_ERROR(cam.CheckNoUnknownKeys());

  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<YamlFields> phases, f.List("speed_profile"));
  if (!phases.empty()) c.speed_profile.clear();
  for (YamlFields& p : phases) {
    SpeedPhase s;
    MOVEDEPTH_RETURN_IF_ERROR(p.Double("speed_mps", &s.speed_mps, 0, 40, true));
    MOVEDEPTH_RETURN_IF_ERROR(p.Double("ramp_s", &s.ramp_s, 0, 3600));
    MOVEDEPTH_RETURN_IF_ERROR(p.Double("hold_s", &s.hold_s, 0, 3600));
    MOVEDEPTH_RETURN_IF_ERROR(p.CheckNoUnknownKeys());
    c.speed_profile.push_back(s);
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<YamlFields> changes, f.List("lane_changes"));
  for (YamlFields& l : changes) {
    LaneChange lc;
    MOVEDEPTH_RETURN_IF_ERROR(l.Double("at_m", &lc.at_m, 0, 1e6, true));
    MOVEDEPTH_RETURN_IF_ERROR(l.Double("length_m", &lc.length_m, 1e-3, 1e4));
    MOVEDEPTH_RETURN_IF_ERROR(l.Double("to_offset_m", &lc.to_offset_m, -10, 10, true));
    MOVEDEPTH_RETURN_IF_ERROR(l.CheckNoUnknownKeys());
    c.lane_changes.push_back(lc);
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields w, f.Child("world"));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("lane_width_m", &c.lane_width_m, 2, 6));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("parking_width_m", &c.parking_width_m, 0, 5));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("sidewalk_width_m", &c.sidewalk_width_m, 0.5, 10));
  MOVEDEPTH_RETURN_IF_ERROR(w.Int("moving_cars", &c.moving_cars, 0, 200));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("traffic_min_gap_m", &c.traffic_min_gap_m, 0.5, 100));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("traffic_headway_s", &c.traffic_headway_s, 0, 10));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("parked_car_density", &c.parked_car_density, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("tree_spacing_m", &c.tree_spacing_m, 2, 1000));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("plain_wall_fraction", &c.plain_wall_fraction, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("repetitive_wall_fraction", &c.repetitive_wall_fraction, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("min_curve_radius_m", &c.min_curve_radius_m, 15, 10000));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("curve_min_deg", &c.curve_min_deg, 0, 180));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("curve_max_deg", &c.curve_max_deg, 0, 180));
  MOVEDEPTH_RETURN_IF_ERROR(w.Double("junction_probability", &c.junction_probability, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(w.CheckNoUnknownKeys());
  MOVEDEPTH_RETURN_IF_ERROR(f.CheckNoUnknownKeys());
  if (c.plain_wall_fraction + c.repetitive_wall_fraction > 1) {
    return InvalidArgument(path + ": key 'world.plain_wall_fraction' + 'world.repetitive_wall_fraction' exceeds 1");
  }
  MOVEDEPTH_RETURN_IF_ERROR(ValidateSynthConfig(c, path));
  return c;
}

}  // namespace movedepth
