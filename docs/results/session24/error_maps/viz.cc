#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cstdio>
#include <cmath>
int main(int argc, char** argv) {
  cv::Mat rgb = cv::imread(argv[1]); cv::Mat g = cv::imread(argv[2], cv::IMREAD_UNCHANGED); cv::Mat d = cv::imread(argv[3], cv::IMREAD_UNCHANGED);
  cv::Mat vis(g.size(), CV_8UC3, cv::Scalar(0,0,0));
  for (int y = 0; y < g.rows; ++y) for (int x = 0; x < g.cols; ++x) {
    double gt = g.at<uint16_t>(y,x)/256.0, n = d.at<uint16_t>(y,x)/256.0;
    if (gt <= 0.1 || gt > 80 || n <= 0) continue;
    double l = std::log(n/gt);  // <0 too near: blue; >0 too far: red
    int a = std::min(255, (int)(std::abs(l)/0.4*255));
    vis.at<cv::Vec3b>(y,x) = l < 0 ? cv::Vec3b(255, 255-a, 255-a) : cv::Vec3b(255-a, 255-a, 255);
  }
  cv::Mat gv; g.convertTo(gv, CV_8U, 255.0/(80*256)); cv::applyColorMap(gv, gv, cv::COLORMAP_JET);
  cv::Mat out; cv::vconcat(std::vector<cv::Mat>{rgb, gv, vis}, out);
  cv::resize(out, out, cv::Size(), 0.6, 0.6);
  cv::imwrite(argv[4], out);
}
