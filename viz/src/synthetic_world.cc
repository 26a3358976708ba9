#include "movedepth/viz/synthetic_world.h"

#include "movedepth/core/synth_layout.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "movedepth/core/file_util.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/core/warp.h"
#include "movedepth/viz/renderer.h"
#include "textures.h"

namespace movedepth {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;
namespace fs = std::filesystem;

constexpr double kStep = 0.25;  // centreline sampling, metres

// ---- Road centreline: straight segments and circular arcs, sampled every kStep metres.
struct Centreline {
  std::vector<Vector2d> p;
  std::vector<double> heading;  // radians from east, counter-clockwise
  std::vector<double> curvature;
  double length() const { return (p.size() - 1) * kStep; }
  // Linear interpolation at arclength s (clamped).
  void At(double s, Vector2d* pos, double* h) const {
    const double x = std::clamp(s / kStep, 0.0, static_cast<double>(p.size() - 1));
    const size_t i = std::min(static_cast<size_t>(x), p.size() - 2);
    const double f = x - i;
    *pos = (1 - f) * p[i] + f * p[i + 1];
    double dh = heading[i + 1] - heading[i];
    dh = std::atan2(std::sin(dh), std::cos(dh));
    *h = heading[i] + f * dh;
  }
  static Vector2d Right(double h) { return {std::sin(h), -std::cos(h)}; }
};

struct Junction {
  double s;  // arclength of the crossing
};

Centreline MakeRoad(cv::RNG& rng, const SynthConfig& c, double length, std::vector<Junction>* junctions) {
  Centreline road;
  Vector2d pos(0, 0);
  double h = rng.uniform(-M_PI, M_PI);
  double s = 0;
  road.p.push_back(pos);
  road.heading.push_back(h);
  road.curvature.push_back(0);
  auto advance = [&](double len, double kappa) {
    const int n = std::max(1, static_cast<int>(std::round(len / kStep)));
    for (int i = 0; i < n; ++i) {
      // Exact arc step of length kStep at constant curvature.
      const double dh = kappa * kStep;
      if (std::abs(kappa) < 1e-12) {
        pos += kStep * Vector2d(std::cos(h), std::sin(h));
      } else {
        pos += Vector2d(std::sin(h + dh) - std::sin(h), -std::cos(h + dh) + std::cos(h)) / kappa;
      }
      h += dh;
      s += kStep;
      road.p.push_back(pos);
      road.heading.push_back(h);
      road.curvature.push_back(kappa);
    }
  };
  bool straight = true;
  while (s < length) {
    if (straight) {
      const double len = rng.uniform(50.0, 130.0);
      if (rng.uniform(0.0, 1.0) < c.junction_probability && len > 60) {
        junctions->push_back({s + len * rng.uniform(0.35, 0.65)});
      }
      advance(len, 0.0);
    } else {
      const double radius = c.min_curve_radius_m * rng.uniform(1.0, 3.0);
      const double angle = rng.uniform(c.curve_min_deg, c.curve_max_deg) * M_PI / 180 * (rng.uniform(0, 2) ? 1 : -1);
      advance(std::abs(angle) * radius, (angle > 0 ? 1 : -1) / radius);
    }
    straight = !straight;
  }
  return road;
}

// ---- Mesh helpers (scene frame, z up).
struct MeshBuilder {
  Mesh m;
  void Quad(const Vector3d& a, const Vector3d& b, const Vector3d& c, const Vector3d& d,
            Eigen::Vector2f ua, Eigen::Vector2f ub, Eigen::Vector2f uc, Eigen::Vector2f ud) {
    const uint32_t base = static_cast<uint32_t>(m.positions.size());
    const Vector3f n = (b - a).cross(d - a).normalized().cast<float>();
    for (const Vector3d* p : {&a, &b, &c, &d}) {
      m.positions.push_back(p->cast<float>());
      m.normals.push_back(n);
    }
    m.uvs.insert(m.uvs.end(), {ua, ub, uc, ud});
    m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  // An oriented box (centre of the base at `base`, heading h, size along/across/up), vertical faces
  // with uv in units of (tile_u, tile_v) metres, plus the top.
  void Box(const Vector3d& base, double h, double len, double wid, double hgt, double tile_u,
           double tile_v, bool top = true, float v0 = 0.0f) {
    const Vector3d f(std::cos(h), std::sin(h), 0), r(std::sin(h), -std::cos(h), 0), up(0, 0, 1);
    const Vector3d c[4] = {base - f * len / 2 - r * wid / 2, base + f * len / 2 - r * wid / 2,
                           base + f * len / 2 + r * wid / 2, base - f * len / 2 + r * wid / 2};
    const double side_len[4] = {len, wid, len, wid};
    for (int i = 0; i < 4; ++i) {
      const Vector3d& a = c[i];
      const Vector3d& b = c[(i + 1) % 4];
      const float u1 = static_cast<float>(side_len[i] / tile_u);
      const float v1 = v0 + static_cast<float>(hgt / tile_v);
      Quad(a, b, b + up * hgt, a + up * hgt, {0, v0}, {u1, v0}, {u1, v1}, {0, v1});
    }
    if (top) {
      Quad(c[0] + up * hgt, c[1] + up * hgt, c[2] + up * hgt, c[3] + up * hgt, {0, 0},
           {static_cast<float>(len / tile_u), 0},
           {static_cast<float>(len / tile_u), static_cast<float>(wid / tile_u)},
           {0, static_cast<float>(wid / tile_u)});
    }
  }
};

// A ribbon along the centreline between lateral offsets a < b (metres right of centre) at height
// z; u = (lat - a) / u_span, v = s / v_period.
Mesh Ribbon(const Centreline& road, double s0, double s1, double a, double b, double z, double u_span,
            double v_period) {
  MeshBuilder mb;
  const int i0 = std::max(0, static_cast<int>(s0 / kStep));
  const int i1 = std::min(static_cast<int>(road.p.size()) - 1, static_cast<int>(s1 / kStep));
  const int stride = 4;  // one quad per metre
  for (int i = i0; i < i1; i += stride) {
    const int j = std::min(i + stride, i1);
    const Vector2d ri = Centreline::Right(road.heading[i]), rj = Centreline::Right(road.heading[j]);
    auto P = [&](int k, const Vector2d& r, double lat) {
      const Vector2d q = road.p[k] + r * lat;
      return Vector3d(q.x(), q.y(), z);
    };
    const float vi = static_cast<float>(i * kStep / v_period), vj = static_cast<float>(j * kStep / v_period);
    const float ua = 0, ub = static_cast<float>((b - a) / u_span);
    // Wound so the normal points up (+z): left edge first.
    mb.Quad(P(i, ri, a), P(j, rj, a), P(j, rj, b), P(i, ri, b), {ua, vi}, {ua, vj}, {ub, vj}, {ub, vi});
  }
  for (Vector3f& n : mb.m.normals) n = Vector3f(0, 0, 1);
  return mb.m;
}

// A vertical strip along the road at lateral offset lat from z0 to z1 (curb faces).
Mesh Strip(const Centreline& road, double lat, double z0, double z1) {
  MeshBuilder mb;
  const int stride = 4;
  for (int i = 0; i + stride < static_cast<int>(road.p.size()); i += stride) {
    const int j = i + stride;
    const Vector2d a = road.p[i] + Centreline::Right(road.heading[i]) * lat;
    const Vector2d b = road.p[j] + Centreline::Right(road.heading[j]) * lat;
    const float v0 = static_cast<float>(i * kStep), v1 = static_cast<float>(j * kStep);
    mb.Quad({a.x(), a.y(), z0}, {b.x(), b.y(), z0}, {b.x(), b.y(), z1}, {a.x(), a.y(), z1}, {0, v0},
            {0, v1}, {0.2f, v1}, {0.2f, v0});
  }
  return mb.m;
}

Mesh CarMesh(double len, double wid) {
  MeshBuilder mb;
  // The car texture's top third (v < 1/3) is the dark glass band: the cabin maps there, the
  // body below it; the underbody keeps the car from floating.
  mb.Box({0, 0, 0.3}, 0, len, wid, 0.75, len, 1.125, true, 0.34f);
  mb.Box({-0.2 * len, 0, 1.05}, 0, 0.55 * len, 0.9 * wid, 0.5, len, 1.5, true, 0.0f);
  mb.Box({0, 0, 0.0}, 0, 0.8 * len, 0.8 * wid, 0.3, len, 1.5, false, 0.0f);
  return mb.m;
}

Pose3 PlanarPose(const Vector2d& p, double z, double h) {
  Pose3 t = Pose3::Identity();
  t.linear() = Eigen::AngleAxisd(h, Vector3d::UnitZ()).matrix();
  t.translation() = Vector3d(p.x(), p.y(), z);
  return t;
}

struct MovingCar {
  int mesh = -1;
  double s0 = 0, speed = 0, lat = 0;
  int dir = 1;
};

// ---- Speed profile -> time, distance.
struct MotionSample {
  double t, speed, distance;
};

std::vector<MotionSample> IntegrateMotion(const SynthConfig& c, int frames) {
  std::vector<MotionSample> out;
  const double dt_frame = 1.0 / c.fps;
  const double end_t = (frames - 1) * dt_frame;
  double t = 0, v = c.speed_profile.front().ramp_s > 0 ? 0.0 : c.speed_profile.front().speed_mps;
  double d = 0;
  size_t phase = 0;
  double phase_t = 0;
  double v_start = v;
  int next_frame = 0;
  const double h = 1e-3;
  auto speed_in_phase = [&](double pt) {
    const SpeedPhase& p = c.speed_profile[phase];
    if (pt < p.ramp_s) return v_start + (p.speed_mps - v_start) * pt / p.ramp_s;
    return p.speed_mps;
  };
  while (next_frame < frames) {
    if (t + 1e-9 >= next_frame * dt_frame) {
      out.push_back({next_frame * dt_frame, v, d});
      ++next_frame;
      if (t > end_t) break;
    }
    const SpeedPhase& p = c.speed_profile[phase];
    double step = std::min(h, next_frame * dt_frame - t);
    step = std::max(step, 1e-9);
    const double v0 = speed_in_phase(phase_t);
    const double v1 = speed_in_phase(phase_t + step);
    d += 0.5 * (v0 + v1) * step;  // exact for the piecewise-linear profile
    t += step;
    phase_t += step;
    v = v1;
    if (phase_t >= p.ramp_s + p.hold_s) {
      phase_t = 0;
      phase = (phase + 1) % c.speed_profile.size();
      v_start = v;
    }
  }
  return out;
}

// ---- Traffic planning. A track is a car's place along the road centreline at every frame.
struct TrafficTrack {
  std::vector<double> s;    // centre of the body, arclength along the centreline (wrapped, [0, L))
  std::vector<double> v;    // signed speed along the centreline, m/s
  std::vector<double> lat;  // lateral offset of the centre, metres right of the centreline
  double half_length = 2.25;
  double half_width = 0.9;
};

constexpr int kTrafficAttempts = 200;
constexpr double kEgoLength = 4.5;           // the ego car's body
constexpr double kEgoCameraAhead = 1.2;      // camera ahead of the body's centre
constexpr double kLateralMargin = 0.5;       // two bodies closer than this side by side share a lane

TrafficTrack MoverTrack(const MovingCar& m, double length, const std::vector<MotionSample>& motion,
                        double road_length) {
  TrafficTrack t;
  t.half_length = length / 2;
  for (const MotionSample& ms : motion) {
    t.s.push_back(std::fmod(m.s0 + m.dir * m.speed * ms.t + 10 * road_length, road_length));
    t.v.push_back(m.dir * m.speed);
    t.lat.push_back(m.lat);
  }
  return t;
}

template <typename SAt, typename OffsetAt>
TrafficTrack EgoTrack(const std::vector<MotionSample>& motion, SAt s_at, OffsetAt offset_at) {
  TrafficTrack t;
  t.half_length = kEgoLength / 2;
  for (const MotionSample& ms : motion) {
    const double s_cam = s_at(ms.distance);
    t.s.push_back(s_cam - kEgoCameraAhead);
    t.v.push_back(ms.speed);
    t.lat.push_back(offset_at(s_cam));
  }
  return t;
}

// True when `a` keeps its clearance from every track in `others` at every frame.
bool TrafficClear(const TrafficTrack& a, const std::vector<TrafficTrack>& others, double road_length,
                  const SynthConfig& c) {
  for (const TrafficTrack& b : others) {
    for (size_t i = 0; i < a.s.size(); ++i) {
      if (std::abs(a.lat[i] - b.lat[i]) >= a.half_width + b.half_width + kLateralMargin) continue;
      double gap = b.s[i] - a.s[i];
      gap -= road_length * std::round(gap / road_length);
      // Rate at which the distance shrinks (> 0: approaching).
      const double closing = std::max(0.0, -(gap >= 0 ? 1.0 : -1.0) * (b.v[i] - a.v[i]));
      const double need = a.half_length + b.half_length + c.traffic_min_gap_m + c.traffic_headway_s * closing;
      if (std::abs(gap) < need) return false;
    }
  }
  return true;
}

std::string KittiTime(double t) {
  // 2026-01-01 12:00:00 + t, nanoseconds.
  const long long ns = static_cast<long long>(std::llround(t * 1e9));
  const long long sec = ns / 1000000000LL, frac = ns % 1000000000LL;
  char buf[64];
  std::snprintf(buf, sizeof(buf), "2026-01-01 %02lld:%02lld:%02lld.%09lld", 12 + sec / 3600,
                (sec / 60) % 60, sec % 60, frac);
  return buf;
}

std::string Num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.12e", v);
  return buf;
}

constexpr double kLat0 = 49.0;
constexpr double kEarthRadius = 6378137.0;

// Inverse of the devkit's Mercator mapping with scale cos(lat0).
void SceneToLatLon(double x, double y, double* lat, double* lon) {
  const double scale = std::cos(kLat0 * M_PI / 180.0);
  const double y0 = scale * kEarthRadius * std::log(std::tan((90.0 + kLat0) * M_PI / 360.0));
  *lon = x * 180.0 / (M_PI * scale * kEarthRadius);
  *lat = 360.0 / M_PI * std::atan(std::exp((y + y0) / (scale * kEarthRadius))) - 90.0;
}

}  // namespace

Result<SynthResult> GenerateSyntheticSequence(const SynthConfig& c, uint64_t seed, int frames,
                                              const std::string& out_dir,
                                              const std::function<void(int, int)>& progress) {
  MOVEDEPTH_RETURN_IF_ERROR(ValidateSynthConfig(c, "synth config"));
  if (frames < 1) return InvalidArgument("--frames must be >= 1");
  using Clock = std::chrono::steady_clock;
  cv::RNG rng(seed * 2654435761ULL + 12345ULL);

  SynthResult result;
  // Motion first: it decides how long the road must be.
  const std::vector<MotionSample> motion = IntegrateMotion(c, frames);
  const double s_start = 25.0;
  const double road_length = s_start + motion.back().distance + 150.0;
  std::vector<Junction> junctions;
  const Centreline road = MakeRoad(rng, c, road_length, &junctions);

  // Camera path: centreline + lateral offset (lane changes by distance), reparametrised by its own
  // arclength so that the speed profile is the camera's true speed.
  auto offset_at = [&](double s) {
    double o = c.lane_offset_m;
    for (const LaneChange& lc : c.lane_changes) {
      const double a = s_start + lc.at_m;
      if (s <= a) break;
      const double f = std::min(1.0, (s - a) / lc.length_m);
      o = o + (lc.to_offset_m - o) * 0.5 * (1 - std::cos(M_PI * f));
      if (f < 1.0) break;
    }
    return o;
  };
  std::vector<Vector2d> cam_path;
  std::vector<double> cam_len;
  for (size_t i = 0; i < road.p.size(); ++i) {
    const double s = i * kStep;
    cam_path.push_back(road.p[i] + Centreline::Right(road.heading[i]) * offset_at(s));
    cam_len.push_back(i == 0 ? 0.0 : cam_len.back() + (cam_path[i] - cam_path[i - 1]).norm());
  }
  const double len_at_start = cam_len[static_cast<size_t>(s_start / kStep)];
  // Where the camera is after `distance` metres of travel: the path segment j (from sample j-1 to
  // j) and the fraction f along it.
  auto locate = [&](double distance) {
    const double target = len_at_start + distance;
    const size_t j = std::min<size_t>(
        cam_len.size() - 1,
        std::max<size_t>(1, std::lower_bound(cam_len.begin(), cam_len.end(), target) - cam_len.begin()));
    const double seg = cam_len[j] - cam_len[j - 1];
    return std::make_pair(j, seg > 0 ? (target - cam_len[j - 1]) / seg : 0.0);
  };
  // Centreline arclength of the camera after `distance` metres of travel.
  auto ego_s = [&](double distance) {
    const auto [j, f] = locate(distance);
    return (j - 1 + f) * kStep;
  };
  auto cam_pose = [&](double distance) {
    const auto [j, f] = locate(distance);
    const Vector2d p = (1 - f) * cam_path[j - 1] + f * cam_path[j];
    const Vector2d d = cam_path[j] - cam_path[j - 1];
    const double h = std::atan2(d.y(), d.x());
    // scene_from_cam: camera z = forward, x = right, y = down.
    const Vector3d fwd(std::cos(h), std::sin(h), 0), right(std::sin(h), -std::cos(h), 0), down(0, 0, -1);
    Pose3 t = Pose3::Identity();
    t.linear().col(0) = right;
    t.linear().col(1) = down;
    t.linear().col(2) = fwd;
    t.translation() = Vector3d(p.x(), p.y(), c.camera_height_m);
    return std::make_pair(t, h);
  };

  // ---- Build the scene.
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<Renderer> renderer, CreateOsmesaRenderer());
  Renderer& r = *renderer;
  auto tex = [&](const cv::Mat& img) { return r.AddTexture(img); };
  const double road_half = c.lane_width_m + c.parking_width_m;
  const double curb_h = 0.15;
  std::map<std::string, std::vector<int>> palette;
  auto add_tex = [&](const std::string& name, int n, auto make) -> Status {
    for (int i = 0; i < n; ++i) {
      MOVEDEPTH_ASSIGN_OR_RETURN(int id, tex(make(rng)));
      palette[name].push_back(id);
    }
    return Status::Ok();
  };
  const double road_period = 12.0;
  MOVEDEPTH_ASSIGN_OR_RETURN(int asphalt, tex(synth::AsphaltTexture(rng, c.lane_width_m, c.parking_width_m, road_period)));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("paving", 1, synth::PavingTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("curb", 1, synth::CurbTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("grass", 1, synth::GrassTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("window", 4, synth::WindowFacadeTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("brick", 2, synth::BrickTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("poster", 3, synth::PosterFacadeTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("plain", 2, synth::PlainTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("repetitive", 2, synth::RepetitiveTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("foliage", 2, synth::FoliageTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("bark", 1, synth::BarkTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("metal", 1, synth::MetalTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("car", 8, synth::CarTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("sky", 1, synth::SkylineTexture));
  MOVEDEPTH_RETURN_IF_ERROR(add_tex("roof", 2, synth::RoofTexture));
  auto pick = [&](const std::string& name) {
    const auto& v = palette[name];
    return v[rng.uniform(0, static_cast<int>(v.size()))];
  };
  auto add_mesh = [&](const Mesh& m, int texture, float light = 1.0f) -> Status {
    if (m.indices.empty()) return Status::Ok();
    return r.AddMesh(m, texture, light).status();
  };

  const double L = road.length();
  MOVEDEPTH_RETURN_IF_ERROR(add_mesh(Ribbon(road, 0, L, -road_half, road_half, 0.0, 2 * road_half, road_period), asphalt));
  const double sw = c.sidewalk_width_m;
  for (int side : {-1, 1}) {
    const double a = side > 0 ? road_half : -road_half - sw;
    MOVEDEPTH_RETURN_IF_ERROR(add_mesh(Ribbon(road, 0, L, a, a + sw, curb_h, 2.0, 2.0), palette["paving"][0]));
    MOVEDEPTH_RETURN_IF_ERROR(add_mesh(Strip(road, side * road_half, 0.0, curb_h), palette["curb"][0]));
  }
  // Cross roads at the junctions: a perpendicular asphalt strip (drawn just above the main road's
  // sidewalks so it wins there).
  for (const Junction& j : junctions) {
    Vector2d p;
    double h;
    road.At(j.s, &p, &h);
    MeshBuilder mb;
    const Vector2d f(std::cos(h), std::sin(h)), rt = Centreline::Right(h);
    const double half = c.lane_width_m, reach = 60.0;
    for (int side : {-1, 1}) {
      const Vector2d a = p + rt * side * road_half * 0.98, b = p + rt * side * reach;
      const Vector2d a0 = a - f * half, a1 = a + f * half, b0 = b - f * half, b1 = b + f * half;
      const double z = curb_h + 0.005;
      mb.Quad({a0.x(), a0.y(), z}, {b0.x(), b0.y(), z}, {b1.x(), b1.y(), z}, {a1.x(), a1.y(), z}, {0, 0},
              {0, static_cast<float>(reach / road_period)}, {1, static_cast<float>(reach / road_period)}, {1, 0});
    }
    for (Vector3f& n : mb.m.normals) n = Vector3f(0, 0, 1);
    MOVEDEPTH_RETURN_IF_ERROR(add_mesh(mb.m, asphalt));
  }
  auto near_junction = [&](double s, double margin) {
    for (const Junction& j : junctions)
      if (std::abs(s - j.s) < c.lane_width_m + margin) return true;
    return false;
  };

  // Buildings, trees, poles and parked cars along both sides.
  for (int side : {-1, 1}) {
    double s = rng.uniform(0.0, 6.0);
    while (s < L - 5) {
      Vector2d p;
      double h;
      road.At(s, &p, &h);
      const double kappa = std::abs(road.curvature[std::min(road.curvature.size() - 1, static_cast<size_t>(s / kStep))]);
      const double max_len = kappa > 1e-6 ? std::clamp(0.25 / kappa, 6.0, 25.0) : 25.0;
      const double len = rng.uniform(6.0, max_len);
      const double gap = rng.uniform(0.0, 1.0) < 0.3 ? rng.uniform(2.0, 8.0) : 0.3;
      const double mid = s + len / 2;
      if (!near_junction(mid, len / 2 + 2.0)) {
        road.At(mid, &p, &h);
        const double depth = rng.uniform(8.0, 14.0);
        const double setback = rng.uniform(0.0, 2.5);
        const Vector2d centre = p + Centreline::Right(h) * side * (road_half + sw + setback + depth / 2);
        const double storeys = rng.uniform(2, 7);
        const double hgt = storeys * 3.0;
        const double pick_kind = rng.uniform(0.0, 1.0);
        int facade;
        if (pick_kind < c.plain_wall_fraction) {
          facade = pick("plain");
        } else if (pick_kind < c.plain_wall_fraction + c.repetitive_wall_fraction) {
          facade = pick("repetitive");
        } else {
          facade = rng.uniform(0, 3) == 0 ? pick("brick") : pick("window");
        }
        MeshBuilder walls;
        walls.Box({centre.x(), centre.y(), curb_h}, h, len, depth, hgt, 4.0, 3.0, false);
        MOVEDEPTH_RETURN_IF_ERROR(add_mesh(walls.m, facade, rng.uniform(0.8f, 1.1f)));
        MeshBuilder roof;
        roof.Box({centre.x(), centre.y(), curb_h + hgt}, h, len, depth, 0.01, 4.0, 3.0, true);
        MOVEDEPTH_RETURN_IF_ERROR(add_mesh(roof.m, pick("roof")));
        if (facade != pick("plain") && rng.uniform(0, 2) == 0) {
          // A shop front on the ground storey, a few cm proud of the facade.
          MeshBuilder shop;
          const Vector2d face = p + Centreline::Right(h) * side * (road_half + sw + setback - 0.05);
          shop.Box({face.x(), face.y(), curb_h}, h, len * 0.9, 0.1, 3.0, 4.0, 3.0, false);
          MOVEDEPTH_RETURN_IF_ERROR(add_mesh(shop.m, pick("poster")));
        }
      }
      s += len + gap;
    }
    // Trees and poles on the sidewalk, parked cars in the parking strip.
    for (double t = rng.uniform(3.0, c.tree_spacing_m); t < L - 3; t += c.tree_spacing_m * rng.uniform(0.7, 1.3)) {
      if (near_junction(t, 3.0)) continue;
      Vector2d p;
      double h;
      road.At(t, &p, &h);
      const Vector2d base = p + Centreline::Right(h) * side * (road_half + 0.9);
      if (rng.uniform(0, 3) > 0) {
        MeshBuilder trunk, crown;
        const double th = rng.uniform(2.0, 3.2);
        trunk.Box({base.x(), base.y(), curb_h}, h, 0.3, 0.3, th, 1.0, 2.0, false);
        const double cs = rng.uniform(2.2, 3.6);
        crown.Box({base.x(), base.y(), curb_h + th}, h + 0.6, cs, cs, cs * 0.9, 2.0, 2.0, true);
        MOVEDEPTH_RETURN_IF_ERROR(add_mesh(trunk.m, palette["bark"][0]));
        MOVEDEPTH_RETURN_IF_ERROR(add_mesh(crown.m, pick("foliage")));
      } else {
        MeshBuilder pole;
        pole.Box({base.x(), base.y(), curb_h}, h, 0.16, 0.16, rng.uniform(4.0, 7.0), 0.5, 2.0, true);
        MOVEDEPTH_RETURN_IF_ERROR(add_mesh(pole.m, palette["metal"][0]));
      }
    }
    if (c.parking_width_m >= 1.8) {
      for (double t = 5.0; t < L - 5; t += 7.0) {
        if (near_junction(t, 5.0) || rng.uniform(0.0, 1.0) >= c.parked_car_density) continue;
        Vector2d p;
        double h;
        road.At(t, &p, &h);
        const Vector2d q = p + Centreline::Right(h) * side * (c.lane_width_m + c.parking_width_m / 2);
        MOVEDEPTH_ASSIGN_OR_RETURN(int id, r.AddMesh(CarMesh(rng.uniform(3.8, 4.8), 1.8), pick("car"), 1.0f));
        MOVEDEPTH_RETURN_IF_ERROR(r.SetMeshPose(id, PlanarPose(q, 0.0, h + (rng.uniform(0, 2) ? 0 : M_PI))));
      }
    }
  }
  // Ground beyond the street and a distant backdrop cylinder (hills and sky).
  Vector2d lo = road.p.front(), hi = road.p.front();
  for (const Vector2d& q : road.p) {
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  const Vector2d centre = (lo + hi) / 2;
  const double radius = (hi - lo).norm() / 2 + 350.0;
  {
    MeshBuilder ground;
    const double e = radius * 1.05;
    ground.Quad({centre.x() - e, centre.y() - e, -0.02}, {centre.x() + e, centre.y() - e, -0.02},
                {centre.x() + e, centre.y() + e, -0.02}, {centre.x() - e, centre.y() + e, -0.02}, {0, 0},
                {static_cast<float>(2 * e / 4), 0}, {static_cast<float>(2 * e / 4), static_cast<float>(2 * e / 4)},
                {0, static_cast<float>(2 * e / 4)});
    for (Vector3f& n : ground.m.normals) n = Vector3f(0, 0, 1);
    MOVEDEPTH_RETURN_IF_ERROR(add_mesh(ground.m, palette["grass"][0]));
    MeshBuilder sky;
    const int segs = 128;
    const double height = 0.6 * radius;
    for (int i = 0; i < segs; ++i) {
      const double a0 = 2 * M_PI * i / segs, a1 = 2 * M_PI * (i + 1) / segs;
      const Vector3d p0(centre.x() + radius * std::cos(a0), centre.y() + radius * std::sin(a0), -5);
      const Vector3d p1(centre.x() + radius * std::cos(a1), centre.y() + radius * std::sin(a1), -5);
      const float u0 = static_cast<float>(4.0 * i / segs), u1 = static_cast<float>(4.0 * (i + 1) / segs);
      sky.Quad(p0, p1, p1 + Vector3d(0, 0, height), p0 + Vector3d(0, 0, height), {u0, 0}, {u1, 0}, {u1, 1}, {u0, 1});
    }
    sky.m.normals.clear();
    MOVEDEPTH_RETURN_IF_ERROR(add_mesh(sky.m, palette["sky"][0]));
  }
  // Independently moving cars, each in its own lane at its own constant speed: oncoming cars in
  // the left lane, cars with the flow in the right one. The ego car's path is scripted, so traffic
  // is planned around it: a candidate (start, speed) is kept only if, at every frame, it stays
  // clear of the ego car and of every car kept before it wherever they share a lane (see
  // TrafficClear); otherwise it is drawn again, and a car that finds no clear plan is left out.
  std::vector<MovingCar> movers;
  std::set<int> mover_ids;
  std::vector<TrafficTrack> tracks;
  tracks.push_back(EgoTrack(motion, [&](double d) { return ego_s(d); }, offset_at));
  for (int i = 0; i < c.moving_cars; ++i) {
    MovingCar m;
    m.dir = rng.uniform(0, 3) == 0 ? 1 : -1;  // mostly oncoming
    m.lat = m.dir > 0 ? c.lane_width_m / 2 : -c.lane_width_m / 2;
    const double len = rng.uniform(3.8, 4.8);
    bool placed = false;
    for (int attempt = 0; attempt < kTrafficAttempts && !placed; ++attempt) {
      m.speed = rng.uniform(5.0, 14.0);
      m.s0 = s_start + rng.uniform(10.0, std::max(20.0, L - s_start - 20.0));
      TrafficTrack t = MoverTrack(m, len, motion, L);
      if (!TrafficClear(t, tracks, L, c)) continue;
      tracks.push_back(std::move(t));
      placed = true;
    }
    if (!placed) continue;
    MOVEDEPTH_ASSIGN_OR_RETURN(m.mesh, r.AddMesh(CarMesh(len, 1.8), pick("car"), 1.0f));
    mover_ids.insert(m.mesh);
    movers.push_back(m);
  }
  result.moving_cars_placed = static_cast<int>(movers.size());
  r.SetBackground(cv::Vec3b(235, 200, 160));

  // ---- Output folders and calibration.
  const std::string drive = out_dir + "/synth_sync";
  for (const char* sub : {synth_layout::kImageDir, synth_layout::kOxtsDir, synth_layout::kDenseDepthDir,
                          synth_layout::kMovingMaskDir}) {
    std::error_code ec;
    fs::create_directories(drive + "/" + sub, ec);
    if (ec) return IoError(drive + "/" + sub + ": cannot create folder (" + ec.message() + ")");
  }
  Intrinsics k;
  k.width = c.width;
  k.height = c.height;
  k.fx = c.fx_norm * c.width;
  k.fy = c.fy_norm * c.height;
  k.cx = (c.width - 1) / 2.0;
  k.cy = (c.height - 1) / 2.0;
  {
    std::string cam = "calib_time: synthetic (movedepth synth)\ncorner_dist: 0\n";
    const std::string p = Num(k.fx) + " 0 " + Num(k.cx) + " 0 0 " + Num(k.fy) + " " + Num(k.cy) + " 0 0 0 1 0";
    for (int i = 0; i < 4; ++i) {
      const std::string n = "0" + std::to_string(i);
      cam += "S_" + n + ": " + std::to_string(c.width) + " " + std::to_string(c.height) + "\n";
      cam += "K_" + n + ": " + Num(k.fx) + " 0 " + Num(k.cx) + " 0 " + Num(k.fy) + " " + Num(k.cy) + " 0 0 1\n";
      cam += "D_" + n + ": 0 0 0 0 0\nR_" + n + ": 1 0 0 0 1 0 0 0 1\nT_" + n + ": 0 0 0\n";
      cam += "S_rect_" + n + ": " + std::to_string(c.width) + " " + std::to_string(c.height) + "\n";
      cam += "R_rect_" + n + ": 1 0 0 0 1 0 0 0 1\nP_rect_" + n + ": " + p + "\n";
    }
    MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(out_dir + "/calib_cam_to_cam.txt", cam));
    // The velodyne and IMU frames coincide with the camera centre (x forward, y left, z up).
    MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(out_dir + "/calib_velo_to_cam.txt",
        "calib_time: synthetic\nR: 0 -1 0 0 0 -1 1 0 0\nT: 0 0 0\ndelta_f: 0 0\ndelta_c: 0 0\n"));
    MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(out_dir + "/calib_imu_to_velo.txt",
        "calib_time: synthetic\nR: 1 0 0 0 1 0 0 0 1\nT: 0 0 0\n"));
    MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(drive + "/oxts/dataformat.txt",
        "lat lon alt roll pitch yaw vn ve vf vl vu ax ay az af al au wx wy wz wf wl wu "
        "pos_accuracy vel_accuracy navstat numsats posmode velmode orimode\n"
        "(synthetic: exact pose; lat/lon by the inverse of the KITTI devkit Mercator mapping, "
        "vf = true forward speed)\n"));
  }

  // ---- Render every frame.
  result.drive_dir = drive;
  result.intrinsics = k;
  RenderCamera cam;
  cam.intrinsics = k;
  cam.near_m = 0.1;
  cam.far_m = 4 * radius;
  std::string image_times, oxts_times;
  std::vector<Pose3> world_from_cam;
  Pose3 cam0_from_scene = Pose3::Identity();
  nlohmann::json frames_json = nlohmann::json::array();
  cv::Mat prev_color;
  double warp_sum[2] = {0, 0};
  long warp_count[2] = {0, 0};
  for (int i = 0; i < frames; ++i) {
    const MotionSample& ms = motion[i];
    const auto [scene_from_cam, heading] = cam_pose(ms.distance);
    for (const MovingCar& m : movers) {
      const double s = std::fmod(m.s0 + m.dir * m.speed * ms.t + 10 * L, L);
      Vector2d p;
      double h;
      road.At(s, &p, &h);
      MOVEDEPTH_RETURN_IF_ERROR(r.SetMeshPose(
          m.mesh, PlanarPose(p + Centreline::Right(h) * m.lat, 0.0, h + (m.dir < 0 ? M_PI : 0.0))));
    }
    auto t0 = Clock::now();
    cam.cam_from_world = scene_from_cam.inverse();
    MOVEDEPTH_ASSIGN_OR_RETURN(RenderOutput out, r.Render(cam));
    result.render_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    t0 = Clock::now();
    cv::Mat mask(out.object_id.size(), CV_8U, cv::Scalar(0));
    int moving = 0;
    for (int y = 0; y < mask.rows; ++y)
      for (int x = 0; x < mask.cols; ++x)
        if (mover_ids.count(out.object_id.at<int>(y, x))) {
          mask.at<uchar>(y, x) = 255;
          ++moving;
        }
    char name[32];
    std::snprintf(name, sizeof(name), "%010d.png", i);
    MOVEDEPTH_RETURN_IF_ERROR(WriteImageAtomically(drive + "/image_02/data/" + name, out.color));
    MOVEDEPTH_RETURN_IF_ERROR(WriteDepthPng(synth_layout::DenseDepthPath(drive, i), out.depth_m));
    MOVEDEPTH_RETURN_IF_ERROR(WriteImageAtomically(synth_layout::MovingMaskPath(drive, i), mask));
    // OXTS record of the camera position and heading (IMU = camera centre).
    double lat, lon;
    const Vector3d pos = scene_from_cam.translation();
    SceneToLatLon(pos.x(), pos.y(), &lat, &lon);
    char rec[512];
    std::snprintf(rec, sizeof(rec),
                  "%.14f %.14f %.9f 0 0 %.12f %.9f %.9f %.9f 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 4 10 5 5 6\n",
                  lat, lon, pos.z(), heading, ms.speed * std::sin(heading), ms.speed * std::cos(heading),
                  ms.speed);
    std::snprintf(name, sizeof(name), "%010d.txt", i);
    MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(drive + "/oxts/data/" + name, rec));
    image_times += KittiTime(ms.t) + "\n";
    oxts_times += KittiTime(ms.t) + "\n";
    if (i == 0) cam0_from_scene = scene_from_cam.inverse();
    world_from_cam.push_back(cam0_from_scene * scene_from_cam);
    result.write_seconds += std::chrono::duration<double>(Clock::now() - t0).count();

    SynthFrameInfo info{i, ms.t, ms.speed, ms.distance, world_from_cam.back(), moving};
    if (i > 0) {
      // Photometric check of the ground truth: warp t-1 into t with GT depth and poses.
      const Pose3 prev_from_cur = world_from_cam[i - 1].inverse() * world_from_cam[i];
      cv::Mat valid;
      const cv::Mat warped = WarpToTarget(prev_color, out.depth_m, k, prev_from_cur, &valid);
      double sum[2] = {0, 0};
      long count[2] = {0, 0};
      for (int y = 0; y < mask.rows; ++y) {
        for (int x = 0; x < mask.cols; ++x) {
          if (!valid.at<uchar>(y, x)) continue;
          const cv::Vec3b a = out.color.at<cv::Vec3b>(y, x), b = warped.at<cv::Vec3b>(y, x);
          const int m = mask.at<uchar>(y, x) ? 1 : 0;
          sum[m] += (std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2])) / 3.0;
          ++count[m];
        }
      }
      for (int m = 0; m < 2; ++m) {
        (m ? info.warp_error_moving : info.warp_error_static) = count[m] ? sum[m] / count[m] : -1.0;
        warp_sum[m] += sum[m];
        warp_count[m] += count[m];
      }
    }
    prev_color = out.color;
    result.frames.push_back(info);
    frames_json.push_back({{"index", i}, {"t", ms.t}, {"speed_mps", ms.speed},
                           {"distance_m", ms.distance}, {"moving_pixels", moving},
                           {"slow", ms.speed < 1.0}, {"warp_error_static", info.warp_error_static},
                           {"warp_error_moving", info.warp_error_moving}});
    if (progress) progress(i + 1, frames);
  }
  result.warp_error_static = warp_count[0] ? warp_sum[0] / warp_count[0] : -1.0;
  result.warp_error_moving = warp_count[1] ? warp_sum[1] / warp_count[1] : -1.0;
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(drive + "/image_02/timestamps.txt", image_times));
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(drive + "/oxts/timestamps.txt", oxts_times));
  MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(drive + "/poses.txt", world_from_cam));
  nlohmann::json phases = nlohmann::json::array();
  for (const SpeedPhase& p : c.speed_profile) {
    phases.push_back({{"speed_mps", p.speed_mps}, {"ramp_s", p.ramp_s}, {"hold_s", p.hold_s}});
  }
  const nlohmann::json meta = {
      {"generator", "movedepth synth"},
      {"seed", seed},
      {"frames", frames},
      {"intrinsics", {{"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}, {"width", k.width}, {"height", k.height}}},
      {"speed_profile", phases},
      {"road_length_m", L},
      {"junctions", junctions.size()},
      {"moving_cars", c.moving_cars},
      {"moving_cars_placed", result.moving_cars_placed},
      {"depth_png", "proj_depth/groundtruth/image_02: uint16 camera z metres*256, 0 = none, 65535 = >= 256 m"},
      {"masks", "moving_masks/image_02: 255 = independently moving car"},
      {"poses", "poses.txt: world_from_cam (KITTI 3x4), world = camera at frame 0"},
      {"slow_threshold_mps", 1.0},
      {"warp_error_static", result.warp_error_static},
      {"warp_error_moving", result.warp_error_moving},
      {"warp_error", "frame t-1 warped into t with GT depth and poses: mean |diff|, grey levels 0..255"},
      {"per_frame", frames_json}};
  // Written last: its presence marks a complete sequence.
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(synth_layout::MetadataPath(drive), meta.dump(1) + "\n"));
  return result;
}

}  // namespace movedepth
