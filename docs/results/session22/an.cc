#include <opencv2/opencv.hpp>
#include <cstdio>
#include <map>
#include <vector>
#include <algorithm>
#include <cmath>
struct Acc { std::vector<double> lr; double absrel = 0; long n = 0; };
static void add(Acc& a, double p, double g) { a.lr.push_back(std::log(p / g)); a.absrel += std::abs(p - g) / g; a.n++; }
static void pr(const char* tag, int k, Acc& a, long tot) {
  if (!a.n) return;
  std::nth_element(a.lr.begin(), a.lr.begin() + a.lr.size() / 2, a.lr.end());
  std::printf("%s %2d: share %5.1f%% absrel %.3f median ratio %.3f  contrib %.4f\n", tag, k, 100.0 * a.n / tot,
              a.absrel / a.n, std::exp(a.lr[a.lr.size() / 2]), a.absrel / tot);
}
int main(int argc, char** argv) {
  std::string gtdir = argv[1], pdir = argv[2];
  std::vector<cv::String> files; cv::glob(gtdir + "/*.png", files);
  std::map<int, Acc> rows, cols, band; long tot = 0; Acc all;
  for (auto& f : files) {
    std::string base = f.substr(f.find_last_of('/') + 1);
    char nm[32]; std::snprintf(nm, 32, "%06d.png", std::atoi(base.c_str())); cv::Mat g16 = cv::imread(f, cv::IMREAD_UNCHANGED), p16 = cv::imread(pdir + "/" + nm, cv::IMREAD_UNCHANGED);
    if (p16.empty()) continue;
    int H = g16.rows, W = g16.cols;
    int r0 = 0.40810811 * H, r1 = 0.99189189 * H, c0 = 0.03594771 * W, c1 = 0.96405229 * W;
    for (int y = r0; y < r1; ++y) for (int x = c0; x < c1; ++x) {
      double g = g16.at<uint16_t>(y, x) / 256.0, p = p16.at<uint16_t>(y, x) / 256.0;
      if (g <= 1e-3 || g > 80 || p <= 0) continue;
      p = std::clamp(p, 1e-3, 80.0);
      add(rows[10 * (y - r0) / (r1 - r0)], p, g); add(cols[10 * (x - c0) / (c1 - c0)], p, g);
      int b = g < 5 ? 0 : g < 10 ? 1 : g < 15 ? 2 : g < 20 ? 3 : g < 30 ? 4 : g < 40 ? 5 : g < 60 ? 6 : 7;
      add(band[b], p, g); add(all, p, g); tot++;
    }
  }
  for (auto& [k, a] : rows) pr("row", k, a, tot);
  for (auto& [k, a] : cols) pr("col", k, a, tot);
  for (auto& [k, a] : band) pr("band", k, a, tot);
  pr("all", 0, all, tot);
}
