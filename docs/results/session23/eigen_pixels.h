// scratch (an2.cc, an4.cc): every valid LiDAR pixel of the written depth inside the Garg crop.
// gtdir: groundtruth's depth PNGs (0000000NNN.png); pdir: reconstruct's depth/ (NNNNNN.png).
#pragma once
#include <opencv2/opencv.hpp>
#include <cstdio>
#include <string>
#include <vector>
// fn(frame name, y, x, crop rows r0..r1, gt metres, prediction metres); done(frame name) after each frame.
template <typename Pixel, typename Done>
void ForEachEigenPixel(const std::string& gtdir, const std::string& pdir, Pixel fn, Done done) {
  std::vector<cv::String> files;
  cv::glob(gtdir + "/*.png", files);
  for (auto& f : files) {
    std::string base = f.substr(f.find_last_of('/') + 1);
    char nm[32];
    std::snprintf(nm, 32, "%06d.png", std::atoi(base.c_str()));
    cv::Mat g16 = cv::imread(f, cv::IMREAD_UNCHANGED), p16 = cv::imread(pdir + "/" + nm, cv::IMREAD_UNCHANGED);
    int H = g16.rows, W = g16.cols;
    int r0 = 0.40810811 * H, r1 = 0.99189189 * H, c0 = 0.03594771 * W, c1 = 0.96405229 * W;
    for (int y = r0; y < r1; ++y)
      for (int x = c0; x < c1; ++x) {
        double g = g16.at<uint16_t>(y, x) / 256.0, p = p16.at<uint16_t>(y, x) / 256.0;
        if (g <= 1e-3 || g > 80 || p <= 0) continue;
        fn(nm, y, x, r0, r1, c0, c1, g, p);
      }
    done(nm);
  }
}
