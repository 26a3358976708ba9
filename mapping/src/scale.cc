#include "movedepth/mapping/scale.h"

#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_plane.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace movedepth {

Result<GroundPlane> FitGroundPlane(const cv::Mat& depth, const Intrinsics& k, const GroundPlaneOptions& o) {
  if (depth.type() != CV_32F) return InvalidArgument("ground plane: depth must be CV_32F");
  // PCL reports degenerate samples on stderr; failures come back as a Status here instead.
  static const bool quiet = (pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS), true);
  (void)quiet;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  const int r0 = static_cast<int>(depth.rows * (1.0 - o.lower_fraction));
  std::vector<float> zs;
  for (int v = r0; v < depth.rows; v += o.pixel_stride) {
    for (int u = 0; u < depth.cols; u += o.pixel_stride) {
      const float z = depth.at<float>(v, u);
      if (!(z > 0) || !std::isfinite(z)) continue;
      const Eigen::Vector3d x = k.Unproject(u, v, z);
      cloud->push_back(pcl::PointXYZ(static_cast<float>(x.x()), static_cast<float>(x.y()), static_cast<float>(x.z())));
      zs.push_back(z);
    }
  }
  if (cloud->size() < 50) return NotFound("ground plane: too few points");
  std::nth_element(zs.begin(), zs.begin() + zs.size() / 2, zs.end());
  const double median_z = zs[zs.size() / 2];
  pcl::SampleConsensusModelPlane<pcl::PointXYZ>::Ptr model(new pcl::SampleConsensusModelPlane<pcl::PointXYZ>(cloud));
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model);
  ransac.setDistanceThreshold(o.inlier_threshold * median_z);
  ransac.setMaxIterations(o.max_iterations);
  if (!ransac.computeModel()) return NotFound("ground plane: RANSAC found no model");
  std::vector<int> inliers;
  ransac.getInliers(inliers);
  Eigen::VectorXf coeffs;
  ransac.getModelCoefficients(coeffs);
  Eigen::VectorXf refined;
  model->optimizeModelCoefficients(inliers, coeffs, refined);
  // The RANSAC band (a few % of the depth) is wider than a curb, so its least-squares plane is
  // pulled towards sidewalks; re-select within a narrow band and refit until it settles.
  for (int round = 0; round < o.refine_rounds; ++round) {
    std::vector<int> narrow;
    model->selectWithinDistance(refined, o.refine_threshold * median_z, narrow);
    if (narrow.size() < 50) break;
    Eigen::VectorXf next;
    model->optimizeModelCoefficients(narrow, refined, next);
    refined = next;
  }
  Eigen::Vector3d n(refined[0], refined[1], refined[2]);
  double d = refined[3];
  const double norm = n.norm();
  n /= norm;
  d /= norm;
  if (n.y() > 0) {  // make the normal point up (camera -y)
    n = -n;
    d = -d;
  }
  GroundPlane g;
  g.normal = n;
  g.height = std::abs(d);
  g.inliers = static_cast<int>(inliers.size());
  g.points = static_cast<int>(cloud->size());
  const double tilt = std::acos(std::clamp(-n.y(), -1.0, 1.0)) * 180.0 / M_PI;
  if (tilt > o.max_tilt_deg) return NotFound("ground plane: best plane is tilted " + std::to_string(tilt) + " deg");
  if (g.inliers < o.min_inlier_ratio * g.points) return NotFound("ground plane: too few inliers");
  return g;
}

std::optional<double> ScaleFromSpeed(double speed_mps, double dt_s, double t_norm, double min_speed_mps) {
  if (!(t_norm > 1e-6) || !(speed_mps > min_speed_mps) || !(dt_s > 0)) return std::nullopt;
  return speed_mps * dt_s / t_norm;
}

void ScaleSmoother::Add(double s) {
  if (!std::isfinite(s) || s <= 0) return;
  values_.push_back(s);
  if (static_cast<int>(values_.size()) > window_) values_.pop_front();
}

double ScaleSmoother::Current(double fallback) const {
  if (values_.empty()) return fallback;
  std::vector<double> v(values_.begin(), values_.end());
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace movedepth

namespace movedepth {

namespace {

// "1,,2", ",1,2" or "1,2,": a field between ',' / ';' separators holds only blanks.
bool HasEmptyField(const std::string& line) {
  if (line.find_first_of(",;") == std::string::npos) return false;
  bool blank = true;  // the current field so far
  for (char c : line) {
    if (c == ',' || c == ';') {
      if (blank) return true;
      blank = true;
    } else if (c != ' ' && c != '\t' && c != '\r') {
      blank = false;
    }
  }
  return blank;
}

}  // namespace

Result<SpeedLog> SpeedLog::Load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open speed log");
  SpeedLog log;
  int line_no = 0;
  bool header_seen = false;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    const std::string where = path + ":" + std::to_string(line_no);
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // UTF-8 byte-order mark
    const size_t p = line.find_first_not_of(" \t\r");
    if (p == std::string::npos || line[p] == '#') continue;
    if (HasEmptyField(line)) return ParseError(where + ": empty field in '" + line.substr(p) + "'");
    for (char& c : line) {
      if (c == ',' || c == ';' || c == '\t') c = ' ';
    }
    std::istringstream s(line);
    std::vector<std::string> tok;
    for (std::string t; s >> t;) tok.push_back(t);
    double v[2];
    bool numeric = tok.size() == 2;
    for (size_t i = 0; numeric && i < 2; ++i) {
      char* end = nullptr;
      v[i] = std::strtod(tok[i].c_str(), &end);
      numeric = end && *end == '\0' && std::isfinite(v[i]);
    }
    // A header is a line of words: no token of it reads as a number (not even nan or inf).
    bool looks_numeric = tok.empty();
    for (const std::string& t : tok) {
      char* end = nullptr;
      std::strtod(t.c_str(), &end);
      looks_numeric = looks_numeric || end != t.c_str();
    }
    if (!numeric && !looks_numeric && log.t_.empty() && !header_seen) {
      header_seen = true;  // one header line before the first sample (e.g. "timestamp_s,speed_mps")
      continue;
    }
    if (!numeric) {
      return ParseError(where + ": expected 'timestamp_s,speed_mps' (two finite numbers), got '" +
                        line.substr(p) + "'");
    }
    if (v[1] < 0) return ParseError(where + ": speed " + tok[1] + " m/s is negative");
    if (!log.t_.empty() && !(v[0] > log.t_.back())) return ParseError(where + ": timestamps must increase");
    log.t_.push_back(v[0]);
    log.v_.push_back(v[1]);
  }
  if (log.t_.size() < 2) return ParseError(path + ": a speed log needs at least 2 samples");
  return log;
}

std::optional<double> SpeedLog::At(double t) const {
  if (t_.empty() || t < t_.front() || t > t_.back()) return std::nullopt;
  const size_t j = std::upper_bound(t_.begin(), t_.end(), t) - t_.begin();
  if (j >= t_.size()) return v_.back();
  const double a = (t - t_[j - 1]) / (t_[j] - t_[j - 1]);
  return v_[j - 1] + a * (v_[j] - v_[j - 1]);
}

}  // namespace movedepth
