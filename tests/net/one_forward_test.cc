// Training and inference run one definition of the network's forward: on a fixed batch in eval
// mode, the trainer's forward gives the depths DepthEstimator::Estimate gives.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "checkpoint.h"
#include "movedepth/net/depth_estimator.h"
#include "movedepth_model.h"
#include "test_util.h"
#include "training_forward.h"

namespace movedepth {
namespace {

std::string Sample(int i) {
  char name[32];
  std::snprintf(name, sizeof(name), "%010d.png", i);
  return std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync/image_02/data/" + name;
}

std::string ShippedModel() { return std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/model_lite.ckpt"; }

torch::Tensor ToTensor(const cv::Mat& bgr) {
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return torch::from_blob(rgb.data, {1, rgb.rows, rgb.cols, 3}, torch::kUInt8).permute({0, 3, 1, 2}).to(torch::kFloat) /
         255.0f;
}

torch::Tensor FromMat(const cv::Mat& m) {
  return torch::from_blob(const_cast<float*>(m.ptr<float>()), {m.rows, m.cols}, torch::kFloat).clone();
}

double MaxRelativeDifference(const torch::Tensor& a, const torch::Tensor& b) {
  return ((a - b).abs() / b.abs().clamp_min(1e-6)).max().item<double>();
}

TEST(OneForward, TrainerForwardEqualsEstimateInEvalMode) {
  Result<net::MoveDepthModel> model = net::LoadCheckpoint(ShippedModel());
  ASSERT_TRUE(model.ok()) << model.status().message();
  const ModelProfile& p = (*model)->profile();
  (*model)->eval();
  EstimatorOptions eo;
  eo.threads = 2;
  eo.fast = false;  // the same 3-D convolution as training (the oneDNN path has its own parity test)
  auto est = DepthEstimator::Load(ShippedModel(), eo);
  ASSERT_TRUE(est.ok()) << est.status().message();

  // Frames at the network size, so that neither side resizes.
  cv::Mat img[3];
  for (int f = 0; f < 3; ++f) {
    cv::Mat full = cv::imread(Sample(10 + f));
    ASSERT_FALSE(full.empty());
    cv::resize(full, img[f], cv::Size(p.width, p.height), 0, 0, cv::INTER_AREA);
  }
  const Intrinsics k_full{0.58 * 640, 1.92 * 192, 319.5, 95.5, 640, 192};
  const Intrinsics k = NetworkIntrinsics(k_full, p);
  Result<DepthEstimate> e = (*est)->Estimate(&img[0], img[1], k);
  ASSERT_TRUE(e.ok()) << e.status().message();

  torch::NoGradGuard ng;
  const torch::Tensor frames[3] = {ToTensor(img[0]), ToTensor(img[1]), ToTensor(img[2])};
  const torch::Tensor kq = net::K4x4(CostVolumeIntrinsics(k, p)).unsqueeze(0);
  const net::TrainingForwardOutputs t = net::TrainingForward(**model, frames, kq, torch::inverse(kq), false);
  const double mono = MaxRelativeDifference(t.depth_mono[0][0], FromMat(e->depth_mono));
  const double mvs = MaxRelativeDifference(t.mvs.depth[0], FromMat(e->depth_mvs));
  const double fused = MaxRelativeDifference(t.depth_fuse[0][0], FromMat(e->depth_fused));
  EXPECT_LE(mono, 1e-5);
  EXPECT_LE(mvs, 1e-5);
  EXPECT_LE(fused, 1e-5);
  // The pose is the same network call: the velocity the estimator used is the trainer's |t| rule.
  const torch::Tensor v = (*model)->VelocityFromPose(t.t_m1);
  EXPECT_NEAR(v[0].item<double>(), e->velocity, 1e-5 * std::max(1.0, std::abs(e->velocity)));
  std::printf("max relative difference: mono %.2e, mvs %.2e, fused %.2e\n", mono, mvs, fused);
}

}  // namespace
}  // namespace movedepth

namespace movedepth {
namespace {

TEST(Checkpoint, HalfPrecisionKeepsBatchNormStatisticsInFloat32) {
  testing::TempDir dir;
  torch::manual_seed(4);
  net::MoveDepthModel model(BuiltinModelProfile("lite").value());
  ASSERT_TRUE(net::SaveCheckpoint(dir / "h.ckpt", *model, true).ok());
  torch::serialize::InputArchive archive;
  archive.load_from(dir / "h.ckpt");
  int buffers = 0, params = 0;
  for (const auto& kv : model->named_buffers(true)) {
    torch::Tensor t;
    ASSERT_TRUE(archive.try_read("model/" + kv.key(), t, true)) << kv.key();
    if (kv.value().is_floating_point()) {
      EXPECT_EQ(t.scalar_type(), torch::kFloat) << kv.key();
      ++buffers;
    }
  }
  for (const auto& kv : model->named_parameters(true)) {
    torch::Tensor t;
    ASSERT_TRUE(archive.try_read("model/" + kv.key(), t, false)) << kv.key();
    EXPECT_EQ(t.scalar_type(), torch::kHalf) << kv.key();
    ++params;
  }
  EXPECT_GT(buffers, 10);  // running_mean / running_var of every BatchNorm
  EXPECT_GT(params, 10);
}

}  // namespace
}  // namespace movedepth
