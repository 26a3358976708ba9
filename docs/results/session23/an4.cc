// diagnosis only: how much would a global power law D' = D^g (then per-frame median scaling) change the scores
#include <opencv2/opencv.hpp>
#include <cstdio>
#include <cmath>
#include <algorithm>
int main(int argc, char** argv) {
  std::string gtdir = argv[1], pdir = argv[2];
  std::vector<cv::String> files; cv::glob(gtdir + "/*.png", files);
  std::vector<std::vector<double>> G, P;
  for (auto& f : files) {
    std::string base = f.substr(f.find_last_of('/') + 1);
    char nm[32]; std::snprintf(nm, 32, "%06d.png", std::atoi(base.c_str()));
    cv::Mat g16 = cv::imread(f, cv::IMREAD_UNCHANGED), p16 = cv::imread(pdir + "/" + nm, cv::IMREAD_UNCHANGED);
    int H = g16.rows, W = g16.cols;
    int r0 = 0.40810811 * H, r1 = 0.99189189 * H, c0 = 0.03594771 * W, c1 = 0.96405229 * W;
    std::vector<double> g, p;
    for (int y = r0; y < r1; ++y) for (int x = c0; x < c1; ++x) {
      double gg = g16.at<uint16_t>(y, x) / 256.0, pp = p16.at<uint16_t>(y, x) / 256.0;
      if (gg <= 1e-3 || gg > 80 || pp <= 0) continue;
      g.push_back(gg); p.push_back(pp);
    }
    G.push_back(g); P.push_back(p);
  }
  auto med = [](std::vector<double> v) { std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end()); return v[v.size() / 2]; };
  for (double gam = 0.5; gam < 1.31; gam += 0.05) {
    double am = 0, amed = 0, d1 = 0; long n = 0;
    for (size_t f = 0; f < G.size(); ++f) {
      std::vector<double> q(P[f].size());
      // keep the 10 m point fixed so the metric scale stays
      for (size_t i = 0; i < q.size(); ++i) q[i] = 10.0 * std::pow(P[f][i] / 10.0, gam);
      double s = med(G[f]) / med(q), a = 0, b = 0;
      for (size_t i = 0; i < q.size(); ++i) {
        double x = std::clamp(q[i], 1e-3, 80.0), y = std::clamp(q[i] * s, 1e-3, 80.0);
        a += std::abs(x - G[f][i]) / G[f][i]; b += std::abs(y - G[f][i]) / G[f][i];
        if (std::max(y / G[f][i], G[f][i] / y) < 1.25) d1++; n++;
      }
      am += a / q.size(); amed += b / q.size();
    }
    std::printf("gamma %.2f metric %.4f median %.4f d1(median) %.3f\n", gam, am / G.size(), amed / G.size(), d1 / n);
  }
}
