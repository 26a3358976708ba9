// diagnosis only: how much would a global power law D' = D^g (then per-frame median scaling) change the scores
#include <cstdio>
#include <cmath>
#include <algorithm>
#include "eigen_pixels.h"
int main(int argc, char** argv) {
  std::vector<std::vector<double>> G(1), P(1);
  ForEachEigenPixel(argv[1], argv[2], [&](const char*, int, int, int, int, int, int, double g, double p) {
    G.back().push_back(g); P.back().push_back(p);
  }, [&](const char*) { G.emplace_back(); P.emplace_back(); });
  G.pop_back(); P.pop_back();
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
