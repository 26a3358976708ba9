// scratch: error image of a written depth PNG against a truth PNG (uint16, metres * 256).
// viz RGB TRUTH DEPTH OUT [sparse]: blue = too near, red = too far (saturated at |log| 0.4);
// dense truth: image / truth / error; "sparse" (LiDAR): image / error dilated 5x5.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cmath>
#include <string>
int main(int argc, char** argv) {
  cv::Mat rgb = cv::imread(argv[1]), g = cv::imread(argv[2], cv::IMREAD_UNCHANGED), d = cv::imread(argv[3], cv::IMREAD_UNCHANGED);
  const bool sparse = argc > 5 && std::string(argv[5]) == "sparse";
  cv::Mat vis(g.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < g.rows; ++y) for (int x = 0; x < g.cols; ++x) {
    double gt = g.at<uint16_t>(y, x) / 256.0, n = d.at<uint16_t>(y, x) / 256.0;
    if (gt <= 0.1 || gt > 80 || n <= 0) continue;
    double l = std::log(n / gt);
    int a = std::min(255, (int)(std::abs(l) / 0.4 * 255));
    vis.at<cv::Vec3b>(y, x) = l < 0 ? cv::Vec3b(255, 255 - a, 255 - a) : cv::Vec3b(255 - a, 255 - a, 255);
  }
  cv::Mat out;
  if (sparse) {
    cv::dilate(vis, vis, cv::Mat::ones(5, 5, CV_8U));
    cv::vconcat(std::vector<cv::Mat>{rgb, vis}, out);
  } else {
    cv::Mat gv;
    g.convertTo(gv, CV_8U, 255.0 / (80 * 256));
    cv::applyColorMap(gv, gv, cv::COLORMAP_JET);
    cv::vconcat(std::vector<cv::Mat>{rgb, gv, vis}, out);
  }
  cv::resize(out, out, cv::Size(), 0.6, 0.6);
  cv::imwrite(argv[4], out);
}
