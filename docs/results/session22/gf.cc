// Experiment: edge-aware refinement of written depth PNGs with the RGB frame as guide.
#include <opencv2/opencv.hpp>
#include <opencv2/ximgproc.hpp>
#include <cstdio>
#include <string>
int main(int argc, char** argv) {
  if (argc < 7) { std::fprintf(stderr, "gf IN_DEPTH_DIR IMG_DIR OUT_DIR mode r eps [first]\n"); return 2; }
  std::string in = argv[1], img = argv[2], out = argv[3], mode = argv[4];
  int r = std::atoi(argv[5]); double eps = std::atof(argv[6]);
  int first = argc > 7 ? std::atoi(argv[7]) : 0;
  std::vector<cv::String> files; cv::glob(in + "/*.png", files);
  for (auto& f : files) {
    std::string base = f.substr(f.find_last_of('/') + 1);
    int j = std::atoi(base.c_str());
    char name[64]; std::snprintf(name, sizeof name, "%010d.png", j + first);
    cv::Mat d16 = cv::imread(f, cv::IMREAD_UNCHANGED), rgb = cv::imread(img + "/" + name, cv::IMREAD_COLOR);
    if (d16.empty() || rgb.empty()) { std::fprintf(stderr, "missing %s / %s\n", f.c_str(), name); return 1; }
    if (rgb.size() != d16.size()) rgb = rgb(cv::Rect(0, 0, d16.cols, d16.rows)).clone();
    cv::Mat d; d16.convertTo(d, CV_32F, 1.0 / 256);
    cv::Mat valid = d > 0;
    cv::Mat ld; cv::log(cv::max(d, 1e-3), ld);
    cv::Mat res;
    cv::Mat g32; rgb.convertTo(g32, CV_32F, 1.0 / 255);
    if (mode == "guided") {
      cv::ximgproc::guidedFilter(g32, ld, res, r, eps);
    } else if (mode == "bilat") {
      cv::ximgproc::jointBilateralFilter(g32, ld, res, 2 * r + 1, eps, r);
    } else if (mode == "wmf") {
      cv::ximgproc::weightedMedianFilter(rgb, ld, res, r, eps);
    } else if (mode == "fgs") {
      cv::ximgproc::fastGlobalSmootherFilter(rgb, ld, res, r, eps);
    } else { res = ld; }
    cv::Mat outd; cv::exp(res, outd);
    outd.setTo(0, ~valid);
    cv::Mat o16; outd.convertTo(o16, CV_16U, 256.0);
    cv::imwrite(out + "/" + base, o16);
  }
  return 0;
}
