#include "movedepth/net/depth_estimator.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "checkpoint.h"
#include "movedepth/core/file_util.h"
#include "movedepth/net/torch_runtime.h"
#include "movedepth_model.h"
#include "pth_reader.h"

namespace movedepth {

struct DepthEstimator::Impl {
  net::MoveDepthModel model{nullptr};
  torch::Device device = torch::kCPU;
  EstimatorOptions options;
  std::vector<StageTime> stages;
  // The last Estimate's current frame (network input) and its MVS features: in a video the next
  // call's previous frame is that frame, and its features are reused (compared exactly).
  torch::Tensor last_input, last_feat;
  // The same for the mirrored pass of flip_average (kept apart so that both passes reuse theirs).
  torch::Tensor last_input_mirrored, last_feat_mirrored;
  int64_t reused_features = 0;
};

namespace {

Result<torch::Device> PickDevice(const std::string& name) {
  if (name == "cpu") return torch::Device(torch::kCPU);
  if (name == "cuda") {
    if (!torch::cuda::is_available()) return InvalidArgument("device 'cuda' asked for but this LibTorch has no usable CUDA device");
    return torch::Device(torch::kCUDA);
  }
  return InvalidArgument("unknown device '" + name + "' (cpu | cuda)");
}

Result<std::unique_ptr<DepthEstimator::Impl>> MakeImpl(net::MoveDepthModel model, const EstimatorOptions& o) {
  auto impl = std::make_unique<DepthEstimator::Impl>();
  ConfigureTorchThreads(o.threads);
  MOVEDEPTH_ASSIGN_OR_RETURN(impl->device, PickDevice(o.device));
  model->to(impl->device);
  model->eval();
  impl->model = model;
  impl->options = o;
  return impl;
}

torch::Tensor ToInput(const cv::Mat& bgr, int w, int h, torch::Device device) {
  cv::Mat resized, rgb;
  const bool down = bgr.cols >= w && bgr.rows >= h;
  cv::resize(bgr, resized, cv::Size(w, h), 0, 0, down ? cv::INTER_AREA : cv::INTER_LINEAR);
  cv::cvtColor(resized, rgb, cv::COLOR_BGR2RGB);
  torch::Tensor t = torch::from_blob(rgb.data, {1, h, w, 3}, torch::kUInt8).clone();
  return (t.permute({0, 3, 1, 2}).to(torch::kFloat) / 255.0f).contiguous().to(device);
}

Pose3 ToPose(const torch::Tensor& m4) {
  const torch::Tensor t = m4.to(torch::kCPU).to(torch::kDouble).contiguous();
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = t[r][c].item<double>();
  return Orthonormalized(m);
}

// Quarter-resolution K (4x4) for the cost volume.
torch::Tensor QuarterK(const Intrinsics& k, const ModelProfile& p) {
  return net::K4x4(CostVolumeIntrinsics(k, p)).unsqueeze(0);  // 1 x 4 x 4
}

cv::Mat ToMat(const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kCPU).to(torch::kFloat).contiguous();
  const int64_t h = c.size(-2), w = c.size(-1);
  return cv::Mat(static_cast<int>(h), static_cast<int>(w), CV_32F, c.data_ptr<float>()).clone();
}

// Resizes depth through inverse depth (bilinear), as the Eigen evaluation does.
cv::Mat ResizeDepth(const cv::Mat& depth, cv::Size size) {
  if (depth.size() == size) return depth;
  cv::Mat inv, out;
  cv::divide(1.0, depth, inv);
  cv::resize(inv, out, size, 0, 0, cv::INTER_LINEAR);
  cv::divide(1.0, out, out);
  return out;
}

// x -> -x: the pose of the mirrored frames, S T S with S = diag(-1, 1, 1).
Pose3 MirroredPose(const Pose3& pose) {
  Eigen::Matrix4d s = Eigen::Matrix4d::Identity();
  s(0, 0) = -1;
  return Pose3(s * pose.matrix() * s);
}

// The blend weight of the plain pass per column (width w): 1 in the rightmost 5 %, 0 in the
// leftmost 5 %, 0.5 in the middle, linear ramps between (Monodepth2's masks).
cv::Mat PlainPassWeight(int w) {
  cv::Mat weight(1, w, CV_32F);
  for (int x = 0; x < w; ++x) {
    const double u = w > 1 ? static_cast<double>(x) / (w - 1) : 0.5;
    const double left = 1.0 - std::clamp(20.0 * (u - 0.05), 0.0, 1.0);           // mirrored pass only
    const double right = 1.0 - std::clamp(20.0 * ((1.0 - u) - 0.05), 0.0, 1.0);  // plain pass only
    weight.at<float>(0, x) = static_cast<float>(right + 0.5 * (1.0 - left - right));
  }
  return weight;
}

// plain * a + flip(mirrored) * (1 - a), a the plain pass's weight (image size); in inverse depth
// with `inverse`.
cv::Mat Blend(const cv::Mat& plain, const cv::Mat& mirrored, const cv::Mat& wa, bool inverse) {
  cv::Mat back, a, b, out;
  cv::flip(mirrored, back, 1);
  if (inverse) {
    cv::divide(1.0, plain, a);
    cv::divide(1.0, back, b);
  } else {
    a = plain;
    b = back;
  }
  out = a.mul(wa) + b.mul(1.0 - wa);
  if (inverse) cv::divide(1.0, out, out);
  return out;
}

}  // namespace

DepthEstimator::DepthEstimator(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DepthEstimator::~DepthEstimator() = default;

Result<std::unique_ptr<DepthEstimator>> DepthEstimator::Create(const ModelProfile& profile, uint64_t seed,
                                                               const EstimatorOptions& o) {
  MOVEDEPTH_RETURN_IF_ERROR(profile.Validate("profile '" + profile.name + "'"));
  torch::manual_seed(seed);
  MOVEDEPTH_ASSIGN_OR_RETURN(auto impl, MakeImpl(net::MoveDepthModel(profile), o));
  return std::unique_ptr<DepthEstimator>(new DepthEstimator(std::move(impl)));
}

Result<std::unique_ptr<DepthEstimator>> DepthEstimator::Load(const std::string& path, const EstimatorOptions& o,
                                                             const std::string& expected_profile) {
  return GuardExceptions(path, [&]() -> Result<std::unique_ptr<DepthEstimator>> {
    MOVEDEPTH_ASSIGN_OR_RETURN(net::MoveDepthModel model, net::LoadCheckpoint(path, expected_profile));
    MOVEDEPTH_ASSIGN_OR_RETURN(auto impl, MakeImpl(model, o));
    return std::unique_ptr<DepthEstimator>(new DepthEstimator(std::move(impl)));
  });
}

Result<std::unique_ptr<DepthEstimator>> DepthEstimator::ImportOfficial(const std::string& dir,
                                                                       const EstimatorOptions& o) {
  MOVEDEPTH_ASSIGN_OR_RETURN(ModelProfile profile, BuiltinModelProfile("official"));
  net::MoveDepthModel model(profile);
  for (const char* module : {"mono_encoder", "mono_depth", "pose_encoder", "pose", "mvs_encoder", "reg3d", "up",
                             "mask_cnn"}) {
    const std::string path = dir + "/" + module + ".pth";
    if (!FileExists(path)) return NotFound(path + ": official checkpoint file is missing");
    MOVEDEPTH_ASSIGN_OR_RETURN(net::NamedTensors tensors, net::ReadStateDictPth(path));
    MOVEDEPTH_RETURN_IF_ERROR(net::LoadSubmoduleStateDict(*model, module, tensors, path));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(auto impl, MakeImpl(model, o));
  return std::unique_ptr<DepthEstimator>(new DepthEstimator(std::move(impl)));
}

Status DepthEstimator::Save(const std::string& path, bool half) const {
  return GuardExceptions(path, [&] { return net::SaveCheckpoint(path, *impl_->model, half); });
}

const ModelProfile& DepthEstimator::profile() const { return impl_->model->profile(); }

int64_t DepthEstimator::num_parameters() const {
  int64_t n = 0;
  for (const auto& p : impl_->model->parameters()) n += p.numel();
  return n;
}

Result<Pose3> DepthEstimator::EstimatePose(const cv::Mat& a, const cv::Mat& b) {
  return GuardExceptions("pose network", [&]() -> Result<Pose3> { return EstimatePoseUnguarded(a, b); });
}

Result<DepthEstimate> DepthEstimator::Estimate(const cv::Mat* prev, const cv::Mat& cur, const Intrinsics& k,
                                               const EstimateOptions& eo) {
  return GuardExceptions("depth network", [&]() -> Result<DepthEstimate> { return EstimateUnguarded(prev, cur, k, eo); });
}

Result<Pose3> DepthEstimator::EstimatePoseUnguarded(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || a.type() != CV_8UC3 || b.size() != a.size() || b.type() != a.type()) {
    return InvalidArgument("pose estimation needs two 8-bit BGR images of the same size");
  }
  const ModelProfile& p = profile();
  torch::NoGradGuard no_grad;
  const torch::Tensor ta = ToInput(a, p.width, p.height, impl_->device);
  const torch::Tensor tb = ToInput(b, p.width, p.height, impl_->device);
  return ToPose(impl_->model->PoseForward(ta, tb, true)[0]);
}

Result<DepthEstimate> DepthEstimator::EstimateUnguarded(const cv::Mat* prev, const cv::Mat& cur, const Intrinsics& k,
                                                        const EstimateOptions& eo) {
  MOVEDEPTH_ASSIGN_OR_RETURN(DepthEstimate plain, EstimateOnce(prev, cur, k, eo));
  if (!eo.flip_average) return plain;
  const std::vector<StageTime> plain_stages = impl_->stages;
  cv::Mat m_prev, m_cur, m_source, m_next;
  cv::flip(cur, m_cur, 1);
  if (prev) cv::flip(*prev, m_prev, 1);
  EstimateOptions mo = eo;
  mo.flip_average = false;
  if (eo.cost_volume_source) {
    cv::flip(*eo.cost_volume_source, m_source, 1);
    mo.cost_volume_source = &m_source;
  }
  if (eo.next) {
    cv::flip(*eo.next, m_next, 1);
    mo.next = &m_next;
  }
  // Both passes warp with the same geometry: the given pose, else the plain pass's PoseNet pose.
  if (eo.cost_volume_prev_from_cur) {
    mo.cost_volume_prev_from_cur = MirroredPose(*eo.cost_volume_prev_from_cur);
  } else if (prev) {
    mo.cost_volume_prev_from_cur = MirroredPose(plain.cam_prev_from_cam_cur);
  }
  if (eo.cost_volume_next_from_cur) mo.cost_volume_next_from_cur = MirroredPose(*eo.cost_volume_next_from_cur);
  std::swap(impl_->last_input, impl_->last_input_mirrored);
  std::swap(impl_->last_feat, impl_->last_feat_mirrored);
  Result<DepthEstimate> mirrored =
      EstimateOnce(prev ? &m_prev : nullptr, m_cur, FlippedIntrinsics(k, ProfileIntrinsicsRule(profile())), mo);
  std::swap(impl_->last_input, impl_->last_input_mirrored);
  std::swap(impl_->last_feat, impl_->last_feat_mirrored);
  if (!mirrored.ok()) return mirrored.status().WithContext("mirrored pass");
  const cv::Mat weight = cv::repeat(PlainPassWeight(cur.cols), cur.rows, 1);
  plain.depth_mono = Blend(plain.depth_mono, mirrored->depth_mono, weight, true);
  plain.depth_mvs = Blend(plain.depth_mvs, mirrored->depth_mvs, weight, true);
  plain.depth_fused = Blend(plain.depth_fused, mirrored->depth_fused, weight, true);
  plain.uncertainty = Blend(plain.uncertainty, mirrored->uncertainty, weight, false);
  for (size_t i = 0; i < plain_stages.size() && i < impl_->stages.size(); ++i) {  // both passes' stage times
    impl_->stages[i].ms += plain_stages[i].ms;
  }
  return plain;
}

Result<DepthEstimate> DepthEstimator::EstimateOnce(const cv::Mat* prev, const cv::Mat& cur, const Intrinsics& k,
                                                   const EstimateOptions& eo) {
  if (cur.empty() || cur.type() != CV_8UC3) return InvalidArgument("current frame must be an 8-bit BGR image");
  if (prev && (prev->size() != cur.size() || prev->type() != cur.type())) {
    return InvalidArgument("previous and current frames differ in size or type");
  }
  if (k.width != cur.cols || k.height != cur.rows) {
    return InvalidArgument("intrinsics are for " + std::to_string(k.width) + "x" + std::to_string(k.height) +
                           " but the frame is " + std::to_string(cur.cols) + "x" + std::to_string(cur.rows));
  }
  MOVEDEPTH_RETURN_IF_ERROR(k.Validate());
  const ModelProfile& p = profile();
  torch::NoGradGuard no_grad;
  net::StageClock clock;
  const bool timed = impl_->options.time_stages && impl_->device.is_cpu();
  net::ForwardInputs in;
  in.cur = ToInput(cur, p.width, p.height, impl_->device);
  in.prev = prev ? ToInput(*prev, p.width, p.height, impl_->device) : in.cur;
  if (prev && eo.cost_volume_source) in.cost_source = ToInput(*eo.cost_volume_source, p.width, p.height, impl_->device);
  // A pose as the network's 1 x 4 x 4 transform.
  auto pose_tensor = [&](const Pose3& pose) {
    const Eigen::Matrix<float, 4, 4, Eigen::RowMajor> rm = pose.matrix().cast<float>();
    return torch::from_blob(const_cast<float*>(rm.data()), {1, 4, 4}, torch::kFloat).clone().to(impl_->device);
  };
  if (prev && eo.next) {
    if (eo.next->size() != cur.size() || eo.next->type() != cur.type()) {
      return InvalidArgument("next and current frames differ in size or type");
    }
    in.next = ToInput(*eo.next, p.width, p.height, impl_->device);
    if (eo.cost_volume_next_from_cur) in.next_from_cur_override = pose_tensor(*eo.cost_volume_next_from_cur);
  }
  in.static_camera = prev == nullptr;
  const torch::Tensor kq = QuarterK(k, p);
  in.K_quarter = kq.to(impl_->device);
  in.invK_quarter = torch::inverse(kq).to(impl_->device);
  if (eo.metric_translation_m) in.metric_translation_m = torch::tensor({static_cast<float>(*eo.metric_translation_m)});
  if (eo.fixed_half_width && prev) in.fixed_half_width = *eo.fixed_half_width;
  if (eo.cost_volume_prev_from_cur && prev) in.prev_from_cur_override = pose_tensor(*eo.cost_volume_prev_from_cur);
  in.fast_inference = impl_->options.fast && impl_->device.is_cpu();
  if (prev && impl_->last_input.defined()) {
    const torch::Tensor& source = in.cost_source.defined() ? in.cost_source : in.prev;
    if (torch::equal(source, impl_->last_input)) {
      in.feat_prev = impl_->last_feat;
      ++impl_->reused_features;
    }
  }
  impl_->last_input = torch::Tensor();  // stays empty if the forward throws
  if (timed) {
    clock.Mark("input");
    in.clock = &clock;
  }
  const net::ForwardOutputs o = impl_->model->Forward(in);
  impl_->last_input = in.cur;
  impl_->last_feat = o.feat_cur;

  DepthEstimate e;
  const cv::Size size = cur.size();
  e.depth_mono = ResizeDepth(ToMat(o.depth_mono), size);
  e.depth_mvs = ResizeDepth(ToMat(o.depth_mvs), size);
  e.depth_fused = ResizeDepth(ToMat(o.depth_fuse), size);
  cv::resize(ToMat(o.uncertainty_full), e.uncertainty, size, 0, 0, cv::INTER_LINEAR);
  e.cam_prev_from_cam_cur = ToPose(in.prev_from_cur_override ? o.pose_net_prev_from_cur[0] : o.prev_from_cur[0]);
  e.velocity = o.velocity[0].item<double>();
  e.range_half_width = o.half_width[0].item<double>();
  e.static_fallback = prev == nullptr;
  if (timed) {
    clock.Mark("output");
    impl_->stages.clear();
    for (const auto& [stage, ms] : clock.ms) impl_->stages.push_back({stage, ms});
  }
  return e;
}

const std::vector<StageTime>& DepthEstimator::last_stage_times() const { return impl_->stages; }
int64_t DepthEstimator::reused_source_features() const { return impl_->reused_features; }

}  // namespace movedepth
