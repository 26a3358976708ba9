// `movedepth eval-depth`: the metric depth PNGs a reconstruct folder wrote, against the drive's
// ground truth (dense synthetic depth where the drive has it, else the Eigen-protocol velodyne
// depth), in metres: no median scaling unless asked.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iterator>

#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_layout.h"
#include "movedepth/core/depth_metrics.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/synth_layout.h"

namespace movedepth {
namespace {

constexpr double kMinDepthM = 1e-3;  // GT and predictions below this are not depth (Eigen protocol)

// Where the error is: the scored pixels pooled over all frames by ground-truth distance, with
// their AbsRel and the median prediction / GT ratio (the band's scale bias; 1 = none).
struct RangeBand {
  double lo_m, hi_m;
  double abs_rel_sum = 0;
  std::vector<float> ratios;
};

// Predictions are scaled and clamped as ImageDepthMetrics does.
void AddToBands(const cv::Mat& gt, const cv::Mat& pred, const cv::Mat& mask, double scale, double max_depth_m,
                std::vector<RangeBand>* bands) {
  for (int y = 0; y < gt.rows; ++y) {
    const float* g = gt.ptr<float>(y);
    const float* p = pred.ptr<float>(y);
    const uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = 0; x < gt.cols; ++x) {
      if (!m[x]) continue;
      const double pv = std::clamp(p[x] * scale, kMinDepthM, max_depth_m);
      for (RangeBand& b : *bands) {
        if (g[x] >= b.lo_m && g[x] < b.hi_m) {
          b.abs_rel_sum += std::abs(pv - g[x]) / g[x];
          b.ratios.push_back(static_cast<float>(pv / g[x]));
          break;
        }
      }
    }
  }
}

}  // namespace

Status RunEvalDepth(const EvalDepthOptions& o, std::ostream& out) {
  if (o.dir.empty() || o.input.empty()) return InvalidArgument("eval-depth needs a reconstruct output folder and --input");
  if (o.stride < 1) return InvalidArgument("--stride must be >= 1");
  const ReconstructLayout layout(o.dir);
  MOVEDEPTH_ASSIGN_OR_RETURN(SummaryInput summary, ReadSummaryInput(layout));
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<KittiRawSource> src, KittiRawSource::Open(o.input, summary.camera));
  const bool dense = IsDirectory(o.input + "/" + synth_layout::kDenseDepthDir);
  DepthMetricsAccumulator acc;
  std::vector<double> ratios;
  const int n = static_cast<int>(summary.source_indices.size());
  int cropped = 0;
  std::vector<RangeBand> bands;  // 0-10, 10-20, 20-40, 40-max m, cut at the depth cap
  const double edges[] = {0.0, 10.0, 20.0, 40.0};
  for (size_t e = 0; e < std::size(edges) && edges[e] < o.max_depth_m; ++e) {
    const double hi = e + 1 < std::size(edges) ? std::min(edges[e + 1], o.max_depth_m) : o.max_depth_m;
    bands.push_back(RangeBand{edges[e], hi, 0.0, {}});
  }
  for (int j = 0; j < n; j += o.stride) {
    const int idx = summary.source_indices[j];
    cv::Mat gt;
    if (dense) {
      MOVEDEPTH_ASSIGN_OR_RETURN(gt, ReadDepthPng(synth_layout::DenseDepthPath(o.input, src->FrameNumber(idx))));
    } else {
      if (!FileExists(src->VelodynePath(idx))) continue;
      Result<cv::Mat> g = src->GroundTruthDepth(idx);
      if (!g.ok() && g.status().code() == StatusCode::kNotFound) {
        out << "  frame " << idx << " not scored: " << g.status().message() << "\n";
        continue;
      }
      MOVEDEPTH_ASSIGN_OR_RETURN(gt, std::move(g));
    }
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat pred, ReadDepthPng(layout.DepthPng(j)));
    // A video codec may drop a row or column to reach an even size (an MP4 of 1242x375 frames
    // decodes as 1242x374): the ground truth is cropped to the prediction's top-left then.
    const int dw = gt.cols - pred.cols, dh = gt.rows - pred.rows;
    if (dw >= 0 && dh >= 0 && dw <= 2 && dh <= 2 && (dw > 0 || dh > 0)) {
      gt = gt(cv::Rect(0, 0, pred.cols, pred.rows)).clone();
      ++cropped;
    }
    if (pred.size() != gt.size()) {
      return InvalidArgument(layout.DepthPng(j) + ": " + std::to_string(pred.cols) + "x" + std::to_string(pred.rows) +
                             " but the ground truth is " + std::to_string(gt.cols) + "x" + std::to_string(gt.rows));
    }
    const cv::Mat mask = EvalMask(gt, kMinDepthM, o.max_depth_m, !dense) & (pred > 0);
    double ratio = 1;
    const DepthMetrics m = ImageDepthMetrics(gt, pred, mask, o.median_scaling, kMinDepthM, o.max_depth_m, &ratio);
    if (m.count == 0) continue;
    acc.Add(m);
    AddToBands(gt, pred, mask, ratio, o.max_depth_m, &bands);
    ratios.push_back(ratio);
  }
  if (acc.images() == 0) return NotFound(o.input + ": no frame of " + o.dir + " has ground-truth depth");
  const DepthMetrics m = acc.Mean();
  char line[256];
  std::snprintf(line, sizeof(line), "depth (%s, %s, %d frames): AbsRel %.4f SqRel %.4f RMSE %.3f RMSElog %.4f d1 %.4f d2 %.4f d3 %.4f\n",
                dense ? "dense GT" : "velodyne GT, Garg crop", o.median_scaling ? "median-scaled" : "metric",
                acc.images(), m.abs_rel, m.sq_rel, m.rmse, m.rmse_log, m.a1, m.a2, m.a3);
  out << line;
  size_t pixels = 0;
  for (const RangeBand& b : bands) pixels += b.ratios.size();
  nlohmann::json bands_json = nlohmann::json::array();
  for (RangeBand& b : bands) {
    if (b.ratios.empty()) continue;
    std::nth_element(b.ratios.begin(), b.ratios.begin() + b.ratios.size() / 2, b.ratios.end());
    const double median_ratio = b.ratios[b.ratios.size() / 2], abs_rel = b.abs_rel_sum / b.ratios.size();
    const double share = static_cast<double>(b.ratios.size()) / pixels;
    std::snprintf(line, sizeof(line), "  GT %4.0f-%-4.0f m: %5.1f %% of the pixels, AbsRel %.4f, median prediction/GT %.3f\n",
                  b.lo_m, b.hi_m, 100 * share, abs_rel, median_ratio);
    out << line;
    bands_json.push_back({{"from_m", b.lo_m}, {"to_m", b.hi_m}, {"pixel_share", share}, {"abs_rel_pooled", abs_rel},
                          {"median_prediction_over_gt", median_ratio}});
  }
  if (cropped > 0) out << "  (" << cropped << " ground-truth frames cropped to the prediction's size, a video codec's even-size crop)\n";
  if (!o.out.empty()) {
    const nlohmann::json j = {{"dir", o.dir}, {"input", o.input}, {"gt", dense ? "dense" : "velodyne"},
                              {"median_scaling", o.median_scaling}, {"frames", acc.images()},
                              {"max_depth_m", o.max_depth_m},
                              {"abs_rel", m.abs_rel}, {"sq_rel", m.sq_rel}, {"rmse", m.rmse}, {"rmse_log", m.rmse_log},
                              {"a1", m.a1}, {"a2", m.a2}, {"a3", m.a3}, {"median_scale_ratios", ratios},
                              {"gt_cropped_to_prediction", cropped}, {"by_range", bands_json}};
    MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(o.out, j.dump(2) + "\n"));
  }
  return Status::Ok();
}

}  // namespace movedepth
