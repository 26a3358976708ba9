#include "movedepth_model.h"

#include <ATen/autocast_mode.h>

#include <map>
#include <set>
#include <sstream>

namespace movedepth::net {

namespace F = torch::nn::functional;
using torch::indexing::Slice;

torch::Tensor K4x4(const Intrinsics& k) {
  return torch::tensor({static_cast<float>(k.fx), 0.f, static_cast<float>(k.cx), 0.f, 0.f, static_cast<float>(k.fy),
                        static_cast<float>(k.cy), 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 0.f, 1.f})
      .view({4, 4});
}

torch::Tensor RotationFromAxisAngle(const torch::Tensor& vec) {
  const torch::Tensor angle = torch::norm(vec, 2, {1}, true);  // B x 1
  const torch::Tensor axis = vec / (angle + 1e-7);
  const torch::Tensor ca = torch::cos(angle), sa = torch::sin(angle);
  const torch::Tensor c = 1 - ca;
  const torch::Tensor x = axis.index({Slice(), Slice(0, 1)}), y = axis.index({Slice(), Slice(1, 2)}),
                      z = axis.index({Slice(), Slice(2, 3)});
  const torch::Tensor xs = x * sa, ys = y * sa, zs = z * sa;
  const torch::Tensor xc = x * c, yc = y * c, zc = z * c;
  const torch::Tensor xyc = x * yc, yzc = y * zc, zxc = z * xc;
  torch::Tensor rot = torch::zeros({vec.size(0), 4, 4}, vec.options());
  auto set = [&](int r, int col, const torch::Tensor& v) { rot.index_put_({Slice(), r, col}, v.squeeze(1)); };
  set(0, 0, x * xc + ca);
  set(0, 1, xyc - zs);
  set(0, 2, zxc + ys);
  set(1, 0, xyc + zs);
  set(1, 1, y * yc + ca);
  set(1, 2, yzc - xs);
  set(2, 0, zxc - ys);
  set(2, 1, yzc + xs);
  set(2, 2, z * zc + ca);
  rot.index_put_({Slice(), 3, 3}, 1.0);
  return rot;
}

torch::Tensor TransformationFromParameters(const torch::Tensor& axisangle, const torch::Tensor& translation,
                                           bool invert) {
  torch::Tensor r = RotationFromAxisAngle(axisangle);
  torch::Tensor t = translation.clone();
  if (invert) {
    r = r.transpose(1, 2);
    t = t * -1;
  }
  torch::Tensor tm = torch::eye(4, translation.options()).unsqueeze(0).repeat({translation.size(0), 1, 1});
  tm.index_put_({Slice(), Slice(0, 3), 3}, t);
  return invert ? torch::matmul(r, tm) : torch::matmul(tm, r);
}

torch::Tensor DispToDepth(const torch::Tensor& disp, double min_depth, double max_depth) {
  const double min_disp = 1.0 / max_depth, max_disp = 1.0 / min_depth;
  return torch::reciprocal(min_disp + (max_disp - min_disp) * disp);
}

torch::Tensor HypothesesFromHalfWidth(const torch::Tensor& prior, const torch::Tensor& s, const ModelProfile& p) {
  const torch::Tensor s4 = s.view({prior.size(0), 1, 1, 1});
  torch::Tensor d_min, d_max;
  if (p.velocity_rule == VelocityRule::kOfficial) {
    d_min = prior / (1 + s4);
    d_max = prior * (1 + s4);
  } else {
    d_min = prior * (1 - s4);
    d_max = prior * (1 + s4);
  }
  const torch::Tensor itv =
      (torch::arange(p.num_bins, prior.options()) / static_cast<double>(p.num_bins - 1)).view({1, -1, 1, 1});
  const torch::Tensor inv_max = torch::reciprocal(d_max), inv_min = torch::reciprocal(d_min);
  return torch::reciprocal(inv_max + (inv_min - inv_max) * itv);
}

torch::Tensor DepthHypotheses(const torch::Tensor& prior, const torch::Tensor& velocity, const ModelProfile& p,
                              torch::Tensor* half_width) {
  const torch::Tensor s = p.velocity_rule == VelocityRule::kOfficial
                              ? (velocity * p.velocity_ratio) * p.depth_bin_fac
                              : torch::clamp(p.beta * velocity, 0.0, p.s_max);
  if (half_width) *half_width = s;
  return HypothesesFromHalfWidth(prior, s, p);
}

torch::Tensor CostVolume(const torch::Tensor& ref, const torch::Tensor& src, const torch::Tensor& hyp,
                         const torch::Tensor& K, const torch::Tensor& invK, const torch::Tensor& src_from_ref,
                         int groups, bool strided) {
  const int64_t b = ref.size(0), c = ref.size(1), h = ref.size(2), w = ref.size(3), d = hyp.size(1);
  torch::Tensor grid;
  {
    torch::NoGradGuard no_grad;
    const auto opts = ref.options();
    const torch::Tensor ys = torch::arange(h, opts).view({h, 1}).expand({h, w});
    const torch::Tensor xs = torch::arange(w, opts).view({1, w}).expand({h, w});
    const torch::Tensor pix = torch::stack({xs.reshape(-1), ys.reshape(-1), torch::ones({h * w}, opts)}, 0);  // 3 x HW
    // Batch index = (sample, bin), as the official code runs each sample with batch = D.
    const torch::Tensor invk = invK.index({Slice(), Slice(0, 3), Slice(0, 3)}).repeat_interleave(d, 0);
    torch::Tensor cam = torch::matmul(invk, pix.unsqueeze(0));                 // BD x 3 x HW
    cam = hyp.reshape({b * d, 1, h * w}) * cam;
    cam = torch::cat({cam, torch::ones({b * d, 1, h * w}, opts)}, 1);        // BD x 4 x HW
    const torch::Tensor p34 = torch::matmul(K, src_from_ref).index({Slice(), Slice(0, 3), Slice()}).repeat_interleave(d, 0);
    const torch::Tensor cp = torch::matmul(p34, cam);                          // BD x 3 x HW
    torch::Tensor uv = cp.index({Slice(), Slice(0, 2)}) / (cp.index({Slice(), Slice(2, 3)}) + 1e-7);
    uv = uv.view({b * d, 2, h, w}).permute({0, 2, 3, 1}).contiguous();
    uv.index({"...", 0}).div_(static_cast<double>(w - 1));
    uv.index({"...", 1}).div_(static_cast<double>(h - 1));
    grid = (uv - 0.5) * 2;
  }
  const torch::Tensor src_rep = src.repeat_interleave(d, 0);
  const torch::Tensor warped = F::grid_sample(
      src_rep, grid, F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kZeros).align_corners(true));
  const torch::Tensor corr = warped.view({b, d, c, h, w}) * ref.unsqueeze(1);
  if (strided) return corr.view({b, d, c / groups, groups, h, w}).mean(2);
  return corr.view({b, d, groups, c / groups, h, w}).mean(3);
}

torch::Tensor LocalMaxDepth(const torch::Tensor& prob, const torch::Tensor& hyp, bool legacy) {
  const int64_t d = prob.size(1);
  const torch::Tensor j = torch::argmax(prob, 1, true);
  const torch::Tensor idx = torch::cat({j - 1, j, j + 1}, 1).clamp(0, d - 1);
  const torch::Tensor pk = torch::gather(prob, 1, idx);
  const torch::Tensor jhat = (pk * idx.to(prob.scalar_type())).sum(1) / (pk.sum(1) + 1e-6);
  const torch::Tensor n = jhat / static_cast<double>(d - 1);
  const torch::Tensor d_first = hyp.select(1, 0), d_last = hyp.select(1, d - 1);  // d_max, d_min
  // legacy: index 0 reads as d_min although bin 0 was warped at d_max (the authors' release).
  const torch::Tensor a = legacy ? d_last : d_first, z = legacy ? d_first : d_last;
  return torch::reciprocal(torch::reciprocal(a) + n * (torch::reciprocal(z) - torch::reciprocal(a)));
}

torch::Tensor Entropy(const torch::Tensor& prob) {
  return -(prob * torch::log(prob.clamp(1e-9, 1.0))).sum(1, true);
}

namespace {
// CPU autocast to bfloat16 while alive (when `on`); nests (restores what it found).
class Bf16Autocast {
 public:
  explicit Bf16Autocast(bool on) : on_(on) {
    if (!on_) return;
    was_enabled_ = at::autocast::is_cpu_enabled();
    was_dtype_ = at::autocast::get_autocast_cpu_dtype();
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
    at::autocast::set_cpu_enabled(true);
    at::autocast::increment_nesting();
  }
  ~Bf16Autocast() {
    if (!on_) return;
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
    at::autocast::set_cpu_enabled(was_enabled_);
    at::autocast::set_autocast_cpu_dtype(was_dtype_);
  }
  Bf16Autocast(const Bf16Autocast&) = delete;
  Bf16Autocast& operator=(const Bf16Autocast&) = delete;

 private:
  bool on_;
  bool was_enabled_ = false;
  at::ScalarType was_dtype_ = at::kBFloat16;
};

// Back from autocast's bfloat16 to float32; float32 and float64 (train precision) pass unchanged.
torch::Tensor Float(const torch::Tensor& t) { return t.scalar_type() == torch::kBFloat16 ? t.to(torch::kFloat) : t; }
}  // namespace

MoveDepthModelImpl::MoveDepthModelImpl(const ModelProfile& p) : profile_(p) {
  mono_encoder = register_module("mono_encoder", ResnetEncoder(p.resnet_layers, 1, p.encoder_width));
  mono_depth = register_module("mono_depth", DepthDecoder(mono_encoder->encoder->num_ch_enc, p.decoder_width));
  pose_encoder = register_module("pose_encoder", ResnetEncoder(p.resnet_layers, 2, p.encoder_width));
  pose = register_module("pose", PoseDecoder(pose_encoder->encoder->num_ch_enc.back(), p.decoder_width));
  mvs_encoder = register_module("mvs_encoder", Fpn4(p.fpn_base));
  reg3d = register_module("reg3d", Reg3d(p.num_groups, p.reg3d_base));
  up = register_module("up", ConvexUpsample(4 * p.fpn_base, 4));
  mask_cnn = register_module("mask_cnn", UncertNet());
}

torch::Tensor MoveDepthModelImpl::PoseForward(const torch::Tensor& a, const torch::Tensor& b, bool invert,
                                              torch::Tensor* pose6_out) {
  torch::Tensor pose6;
  {
    Bf16Autocast autocast(bf16_autocast_);
    pose6 = pose->forward(pose_encoder->forward(torch::cat({a, b}, 1))[4]);
  }
  pose6 = Float(pose6);
  if (pose6_out) *pose6_out = pose6;
  return TransformationFromParameters(pose6.index({Slice(), Slice(0, 3)}), pose6.index({Slice(), Slice(3, 6)}), invert);
}

std::vector<torch::Tensor> MoveDepthModelImpl::MonoForward(const torch::Tensor& img) {
  std::vector<torch::Tensor> disp;
  {
    Bf16Autocast autocast(bf16_autocast_);
    disp = mono_depth->forward(mono_encoder->forward(img), profile_.disparity_linear_above);
  }
  for (torch::Tensor& d : disp) d = Float(d);
  return disp;
}

torch::Tensor MoveDepthModelImpl::VelocityFromPose(const torch::Tensor& prev_from_cur) const {
  const torch::Tensor t = prev_from_cur.index({Slice(), Slice(0, 3), 3});
  if (profile_.velocity_rule == VelocityRule::kOfficial) return t.select(1, 2).clone();
  return profile_.velocity_ratio * t.norm(2, {1});
}

torch::Tensor MoveDepthModelImpl::Prior(const torch::Tensor& disp2) const {
  return DispToDepth(disp2.detach(), profile_.min_depth, profile_.max_depth);
}

torch::Tensor MoveDepthModelImpl::Hypotheses(const torch::Tensor& prior, const torch::Tensor& velocity,
                                             std::optional<double> fixed, torch::Tensor* half_width) const {
  const ModelProfile& p = profile_;
  if (!fixed) return DepthHypotheses(prior, velocity, p, half_width);
  const torch::Tensor s = torch::full({prior.size(0)}, *fixed, prior.options());
  if (half_width) *half_width = s;
  return HypothesesFromHalfWidth(prior, s, p);
}

std::pair<torch::Tensor, torch::Tensor> MoveDepthModelImpl::MvsEncode(const torch::Tensor& img) {
  Bf16Autocast autocast(bf16_autocast_);
  auto [feat, context] = mvs_encoder->forward(img);
  return {Float(feat), Float(context)};
}

MvsOutputs MoveDepthModelImpl::MvsForward(const torch::Tensor& feat_cur, const torch::Tensor& context,
                                          const torch::Tensor& feat_prev, const torch::Tensor& hyp,
                                          const torch::Tensor& K_quarter, const torch::Tensor& invK_quarter,
                                          const torch::Tensor& prev_from_cur, bool fast_inference, bool full,
                                          StageClock* clock, const torch::Tensor& feat_next,
                                          const torch::Tensor& next_from_cur) {
  const ModelProfile& p = profile_;
  MvsOutputs o;
  torch::Tensor cost = CostVolume(feat_cur, feat_prev, hyp, K_quarter, invK_quarter, prev_from_cur, p.num_groups,
                                  p.strided_grouping);
  if (feat_next.defined()) {  // two-sided: the mean of both sources' correlations
    cost = 0.5 * (cost + CostVolume(feat_cur, feat_next, hyp, K_quarter, invK_quarter, next_from_cur, p.num_groups,
                                    p.strided_grouping));
  }
  o.cost_mean_g = cost.mean(2);
  if (p.one_source_weighting) {
    const torch::Tensor weight = std::get<0>(torch::softmax(o.cost_mean_g, 1).max(1)).unsqueeze(1).unsqueeze(1);
    cost = (weight * cost + 0) / (weight + 1e-8);
  }
  o.cost = cost;
  if (clock) clock->Mark("cost_volume");
  {
    Bf16Autocast autocast(bf16_autocast_);
    o.prob = reg3d->forward(cost.permute({0, 2, 1, 3, 4}), fast_inference);
  }
  o.prob = torch::softmax(Float(o.prob), 1);
  o.depth_quarter = LocalMaxDepth(o.prob, hyp, p.legacy_reversed_bins);
  if (clock) clock->Mark("unet3d");
  if (!full) return o;
  o.depth = up->forward(o.depth_quarter, context);
  if (clock) clock->Mark("upsample");
  o.entropy = Entropy(o.prob);
  o.uncertainty = mask_cnn->forward(o.entropy);
  const int64_t hh = o.depth.size(-2), ww = o.depth.size(-1);
  o.uncertainty_full = F::interpolate(
      o.uncertainty,
      F::InterpolateFuncOptions().size(std::vector<int64_t>{hh, ww}).mode(torch::kBilinear).align_corners(true));
  return o;
}

ForwardOutputs MoveDepthModelImpl::Forward(const ForwardInputs& in) {
  const ModelProfile& p = profile_;
  ForwardOutputs o;
  o.disp = MonoForward(in.cur);
  if (in.clock) in.clock->Mark("mono");
  torch::Tensor pose6;
  const torch::Tensor prev_from_cur = PoseForward(in.prev, in.cur, true, &pose6);
  if (in.clock) in.clock->Mark("pose");
  o.axisangle = pose6.index({Slice(), Slice(0, 3)});
  o.translation = pose6.index({Slice(), Slice(3, 6)});
  const int64_t b = in.cur.size(0);
  {
    torch::NoGradGuard no_grad;
    o.pose_net_prev_from_cur = prev_from_cur.detach();
    o.prev_from_cur = in.static_camera              ? torch::eye(4, in.cur.options()).unsqueeze(0).repeat({b, 1, 1})
                      : in.prev_from_cur_override ? in.prev_from_cur_override->to(in.cur.options())
                                                  : prev_from_cur.detach();
    if (p.velocity_rule == VelocityRule::kPaper && in.static_camera) {
      o.velocity = torch::zeros({b}, in.cur.options());
    } else if (p.velocity_rule == VelocityRule::kPaper && in.metric_translation_m) {
      o.velocity = in.metric_translation_m->to(in.cur.options());
    } else {
      o.velocity = VelocityFromPose(o.prev_from_cur);
    }
    o.prior = Prior(o.disp[2]);
    o.hypotheses = Hypotheses(o.prior, o.velocity, in.fixed_half_width, &o.half_width);
  }
  const auto [feat_cur, context] = MvsEncode(in.cur);
  const torch::Tensor feat_prev =
      in.feat_prev.defined() ? in.feat_prev : MvsEncode(in.cost_source.defined() ? in.cost_source : in.prev).first;
  o.feat_cur = feat_cur;
  torch::Tensor feat_next, next_from_cur;
  if (in.next.defined() && !in.static_camera) {
    feat_next = MvsEncode(in.next).first;
    next_from_cur = in.next_from_cur_override ? in.next_from_cur_override->to(in.cur.options())
                                              : PoseForward(in.cur, in.next, false).detach();
  }
  if (in.clock) in.clock->Mark("mvs_features");
  MvsOutputs m = MvsForward(feat_cur, context, feat_prev, o.hypotheses, in.K_quarter, in.invK_quarter, o.prev_from_cur,
                            in.fast_inference, true, in.clock, feat_next, next_from_cur);
  o.cost = m.cost;
  o.cost_mean_g = m.cost_mean_g;
  o.prob = m.prob;
  o.depth_mvs_quarter = m.depth_quarter;
  o.depth_mvs = m.depth;
  o.entropy = m.entropy;
  o.uncertainty = m.uncertainty;
  o.uncertainty_full = m.uncertainty_full;
  o.depth_mono = DispToDepth(o.disp[0], p.min_depth, p.max_depth);
  o.depth_fuse = (1 - o.uncertainty_full) * o.depth_mvs.unsqueeze(1) + o.uncertainty_full * o.depth_mono;
  if (in.clock) in.clock->Mark("uncertainty_fusion");
  return o;
}

}  // namespace movedepth::net

namespace movedepth::net {

Status LoadSubmoduleStateDict(MoveDepthModelImpl& model, const std::string& module,
                              const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                              const std::string& source) {
  std::shared_ptr<torch::nn::Module> sub;
  for (const auto& child : model.named_children()) {
    if (child.key() == module) sub = child.value();
  }
  if (!sub) return InvalidArgument(source + ": unknown sub-module '" + module + "'");
  std::map<std::string, torch::Tensor> targets;
  for (const auto& kv : sub->named_parameters(true)) targets[kv.key()] = kv.value();
  for (const auto& kv : sub->named_buffers(true)) targets[kv.key()] = kv.value();
  std::set<std::string> seen;
  torch::NoGradGuard no_grad;
  for (const auto& [key, value] : tensors) {
    auto it = targets.find(key);
    if (it == targets.end()) {
      return InvalidArgument(source + ": key '" + module + "/" + key + "' does not exist in this model profile");
    }
    if (it->second.sizes() != value.sizes()) {
      std::ostringstream s;
      s << source << ": key '" << module << "/" << key << "' has shape " << value.sizes() << ", the model expects "
        << it->second.sizes();
      return InvalidArgument(s.str());
    }
    it->second.copy_(value.to(it->second.scalar_type()));
    seen.insert(key);
  }
  for (const auto& [key, t] : targets) {
    if (!seen.count(key)) return InvalidArgument(source + ": key '" + module + "/" + key + "' is missing");
  }
  return Status::Ok();
}

}  // namespace movedepth::net
