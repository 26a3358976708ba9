// scratch: tracks vs dense GT vs written depth, per GT band
#include <opencv2/imgcodecs.hpp>
#include <opencv2/core.hpp>
#include <cstdio>
#include <vector>
#include <algorithm>
#include <map>
#include <cmath>
#include <numeric>
int main(int argc, char** argv) {
  const char* tracks = argv[1]; const char* gtdir = argv[2]; const char* outdir = argv[3];
  FILE* f = std::fopen(tracks, "r");
  int j, src; float u, v, z, w;
  std::map<int, std::vector<std::vector<float>>> by;
  while (std::fscanf(f, "%d %d %f %f %f %f", &j, &src, &u, &v, &z, &w) == 6) by[j].push_back({(float)src, u, v, z, w});
  const double edges[] = {0, 10, 20, 40, 80};
  std::vector<double> tr[4], nt[4], tw[4];
  std::vector<double> alln[4];
  for (auto& [jj, pts] : by) {
    char p[512];
    std::snprintf(p, sizeof p, "%s/%010d.png", gtdir, (int)pts[0][0]);
    cv::Mat g = cv::imread(p, cv::IMREAD_UNCHANGED);
    std::snprintf(p, sizeof p, "%s/depth/%06d.png", outdir, jj);
    cv::Mat d = cv::imread(p, cv::IMREAD_UNCHANGED);
    if (g.empty() || d.empty()) { std::fprintf(stderr, "missing %s\n", p); continue; }
    for (auto& q : pts) {
      int x = std::lround(q[1]), y = std::lround(q[2]);
      if (x < 0 || y < 0 || x >= g.cols || y >= g.rows) continue;
      double gt = g.at<uint16_t>(y, x) / 256.0, net = d.at<uint16_t>(y, x) / 256.0;
      if (gt <= 1e-3 || net <= 0) continue;
      for (int b = 0; b < 4; ++b) if (gt >= edges[b] && gt < edges[b + 1]) {
        tr[b].push_back(q[3] / gt); nt[b].push_back(net / gt); tw[b].push_back(q[4]);
      }
    }
  }
  auto med = [](std::vector<double> a) { if (a.empty()) return 0.0; std::sort(a.begin(), a.end()); return a[a.size() / 2]; };
  auto absrel = [](const std::vector<double>& a) { double s = 0; for (double r : a) s += std::abs(r - 1); return a.empty() ? 0 : s / a.size(); };
  for (int b = 0; b < 4; ++b)
    std::printf("%g-%g m: %zu pts, track/gt median %.3f absrel %.3f | net/gt at tracks median %.3f absrel %.3f | mean weight %.2f\n",
                edges[b], edges[b + 1], tr[b].size(), med(tr[b]), absrel(tr[b]), med(nt[b]), absrel(nt[b]),
                tw[b].empty() ? 0 : std::accumulate(tw[b].begin(), tw[b].end(), 0.0) / tw[b].size());
}
