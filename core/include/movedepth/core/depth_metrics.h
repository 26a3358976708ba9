// Depth evaluation metrics, the Eigen protocol (spec §5): per-image metrics over valid pixels,
// then averaged over images.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace movedepth {

struct DepthMetrics {
  double abs_rel = 0, sq_rel = 0, rmse = 0, rmse_log = 0, a1 = 0, a2 = 0, a3 = 0;
  int count = 0;  // images (for averages) or pixels (for one image)
};

// Valid-pixel mask: min_depth < gt < max_depth, and the Garg/Eigen crop when `garg_crop`
// (rows [0.40810811 h, 0.99189189 h), cols [0.03594771 w, 0.96405229 w)). `extra` (CV_8U, may be
// empty) is and-ed in.
cv::Mat EvalMask(const cv::Mat& gt, double min_depth, double max_depth, bool garg_crop,
                 const cv::Mat& extra = cv::Mat());

// Metrics of one image over `mask`. With `median_scaling` the prediction is first multiplied by
// median(gt) / median(pred) over the mask (written to *ratio); then clamped to
// [min_depth, max_depth]. Returns count 0 when the mask is empty.
DepthMetrics ImageDepthMetrics(const cv::Mat& gt, const cv::Mat& pred, const cv::Mat& mask,
                               bool median_scaling, double min_depth, double max_depth,
                               double* ratio = nullptr);

// Running mean over images.
class DepthMetricsAccumulator {
 public:
  void Add(const DepthMetrics& m);
  DepthMetrics Mean() const;
  int images() const { return n_; }

 private:
  DepthMetrics sum_;
  int n_ = 0;
};

}  // namespace movedepth
