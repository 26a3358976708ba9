// scratch: AbsRel by image cell (3 x 5 over the Garg crop) and the share of >1.5x outliers.
#include <algorithm>
#include <cmath>
#include "eigen_pixels.h"
int main(int argc, char** argv) {
  double grid[3][5] = {}; long gn[3][5] = {}; long tot = 0;
  double over = 0, under = 0, mid = 0; long nover = 0, nunder = 0;
  double fa = 0; long fn = 0;
  ForEachEigenPixel(argv[1], argv[2], [&](const char*, int y, int x, int r0, int r1, int c0, int c1, double g, double p) {
    p = std::clamp(p, 1e-3, 80.0);
    double e = std::abs(p - g) / g; tot++; fa += e; fn++;
    if (p / g > 1.5) { over += e; nover++; } else if (p / g < 1 / 1.5) { under += e; nunder++; } else mid += e;
    int ry = 3 * (y - r0) / (r1 - r0), cx = 5 * (x - c0) / (c1 - c0);
    if (ry < 3) { grid[ry][cx] += e; gn[ry][cx]++; }
  }, [&](const char* nm) { std::printf("%s absrel %.3f\n", nm, fa / fn); fa = 0; fn = 0; });
  for (int r = 0; r < 3; ++r) { for (int c = 0; c < 5; ++c) std::printf(" %.3f(%4.1f%%)", grid[r][c] / gn[r][c], 100.0 * gn[r][c] / tot); std::printf("\n"); }
  std::printf("over>1.5: share %.1f%% contrib %.4f; under<0.67: share %.1f%% contrib %.4f; mid contrib %.4f\n",
              100.0 * nover / tot, over / tot, 100.0 * nunder / tot, under / tot, mid / tot);
}
