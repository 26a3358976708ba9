#include <opencv2/opencv.hpp>
#include <cstdio>
#include <cmath>
int main(int argc, char** argv) {
  std::string gtdir = argv[1], pdir = argv[2];
  std::vector<cv::String> files; cv::glob(gtdir + "/*.png", files);
  double grid[3][5] = {}; long gn[3][5] = {}; long tot = 0;
  double over = 0, under = 0, mid = 0; long nover = 0, nunder = 0;
  for (auto& f : files) {
    std::string base = f.substr(f.find_last_of('/') + 1);
    char nm[32]; std::snprintf(nm, 32, "%06d.png", std::atoi(base.c_str()));
    cv::Mat g16 = cv::imread(f, cv::IMREAD_UNCHANGED), p16 = cv::imread(pdir + "/" + nm, cv::IMREAD_UNCHANGED);
    int H = g16.rows, W = g16.cols;
    int r0 = 0.40810811 * H, r1 = 0.99189189 * H, c0 = 0.03594771 * W, c1 = 0.96405229 * W;
    double fa = 0; long fn = 0;
    for (int y = r0; y < r1; ++y) for (int x = c0; x < c1; ++x) {
      double g = g16.at<uint16_t>(y, x) / 256.0, p = p16.at<uint16_t>(y, x) / 256.0;
      if (g <= 1e-3 || g > 80 || p <= 0) continue;
      p = std::clamp(p, 1e-3, 80.0);
      double e = std::abs(p - g) / g; tot++; fa += e; fn++;
      if (p / g > 1.5) { over += e; nover++; } else if (p / g < 1 / 1.5) { under += e; nunder++; } else mid += e;
      int ry = 3 * (y - r0) / (r1 - r0), cx = 5 * (x - c0) / (c1 - c0);
      if (ry < 3) { grid[ry][cx] += e; gn[ry][cx]++; }
    }
    std::printf("%s absrel %.3f\n", nm, fa / fn);
  }
  for (int r = 0; r < 3; ++r) { for (int c = 0; c < 5; ++c) std::printf(" %.3f(%4.1f%%)", grid[r][c] / gn[r][c], 100.0 * gn[r][c] / tot); std::printf("\n"); }
  std::printf("over>1.5: share %.1f%% contrib %.4f; under<0.67: share %.1f%% contrib %.4f; mid contrib %.4f\n",
              100.0 * nover / tot, over / tot, 100.0 * nunder / tot, under / tot, mid / tot);
}
