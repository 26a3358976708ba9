// The trainer's data path and losses (spec §0, §3, §4), shared by `train` and adaptation.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <random>

#include "checkpoint.h"
#include "losses.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/synth_layout.h"
#include "training_internal.h"

namespace movedepth::net {

namespace F = torch::nn::functional;
using torch::indexing::Slice;


TrainingForwardOutputs TrainingForward(MoveDepthModelImpl& m, const torch::Tensor frames[3], const torch::Tensor& Kq,
                                       const torch::Tensor& invKq, bool velocity_warmup,
                                       const torch::Tensor& metric_velocity, const torch::Tensor& source,
                                       bool frozen_mono_pose, const torch::Tensor& geo_source_from_cur_m,
                                       const torch::Tensor& geo_step_m, bool pose_alone) {
  const ModelProfile& p = m.profile();
  TrainingForwardOutputs o;
  {
    std::optional<torch::NoGradGuard> frozen;
    if (frozen_mono_pose) frozen.emplace();
    // Poses: T_{0->-1} (inverted) and T_{0->+1}.
    o.t_m1 = m.PoseForward(frames[0], frames[1], true, &o.pose6_m1);
    o.t_p1 = m.PoseForward(frames[1], frames[2], false);
    o.t_source = source.defined() ? m.PoseForward(source, frames[1], true) : o.t_m1;
    std::optional<torch::NoGradGuard> depth_frozen;
    if (pose_alone) depth_frozen.emplace();
    o.disp = m.MonoForward(frames[1]);
  }
  if (pose_alone) return o;
  {
    // MVS branch: detached prior and pose.
    torch::NoGradGuard ng;
    o.t_cost_volume = o.t_source.detach();
    if (geo_source_from_cur_m.defined() && geo_step_m.defined()) {
      const torch::Tensor geo = geo_source_from_cur_m.to(o.t_m1.options());
      const torch::Tensor step = geo_step_m.to(o.t_m1.options());
      const torch::Tensor usable = torch::isfinite(geo).flatten(1).all(1) & torch::isfinite(step) & (step > 0.01);
      const torch::Tensor unit_len = o.t_m1.detach().index({Slice(), Slice(0, 3), 3}).norm(2, {1});  // units
      const torch::Tensor scale = torch::where(usable, unit_len / torch::where(usable, step, torch::ones_like(step)),
                                               torch::zeros_like(step));
      torch::Tensor warp = torch::nan_to_num(geo);
      warp.index({Slice(), Slice(0, 3), 3}).mul_(scale.unsqueeze(1));
      o.t_cost_volume = torch::where(usable.view({-1, 1, 1}), warp, o.t_cost_volume);
    }
    torch::Tensor v = m.VelocityFromPose(o.t_cost_volume);
    if (metric_velocity.defined() && p.velocity_rule == VelocityRule::kPaper) {
      const torch::Tensor known = metric_velocity.to(v.options());
      v = torch::where(torch::isnan(known), v, known);
    }
    o.hypotheses =
        m.Hypotheses(m.Prior(o.disp[2]), v, velocity_warmup ? std::optional<double>(p.depth_bin_fac) : std::nullopt);
  }
  std::tie(o.feat_cur, o.context) = m.MvsEncode(frames[1]);
  o.feat_prev = m.MvsEncode(source.defined() ? source : frames[0]).first;
  o.mvs = m.MvsForward(o.feat_cur, o.context, o.feat_prev, o.hypotheses, Kq, invKq, o.t_cost_volume, false);
  o.depth_mono = DispToDepth(o.disp[0], p.min_depth, p.max_depth).detach();
  o.depth_fuse = o.mvs.uncertainty_full * o.depth_mono + (1 - o.mvs.uncertainty_full) * o.mvs.depth.unsqueeze(1).detach();
  return o;
}


namespace training {

Result<Sequence> DecodeSequence(FrameSource& src, int first, int end, const ModelProfile& p, const SpeedAt& speed_at,
                                bool ground_truth_poses) {
  Sequence s;
  s.path = src.path();
  s.k = NetworkIntrinsics(src.intrinsics(), p);
  for (int i = first; i < end; ++i) {
    Result<Frame> fr = src.Read(i);
    if (!fr.ok() && fr.status().code() == StatusCode::kOutOfRange && i > first) break;  // a video's count was high
    if (!fr.ok()) return fr.status().WithContext("frame " + std::to_string(i));
    const Frame& f = *fr;
    cv::Mat small, rgb;
    cv::resize(f.image, small, cv::Size(p.width, p.height), 0, 0, cv::INTER_AREA);
    cv::cvtColor(small, rgb, cv::COLOR_BGR2RGB);
    s.rgb.push_back(rgb);
    s.timestamp_s.push_back(f.timestamp_s);
    s.speed_mps.push_back(speed_at ? speed_at(f.timestamp_s) : f.speed_mps);
    if (ground_truth_poses) s.world_from_cam.push_back(src.GroundTruthWorldFromCam(i));
  }
  if (ground_truth_poses && std::none_of(s.world_from_cam.begin(), s.world_from_cam.end(),
                                         [](const std::optional<Pose3>& q) { return q.has_value(); })) {
    s.world_from_cam.clear();
  }
  if (s.rgb.size() < 3) {
    return InvalidArgument("needs at least 3 frames to learn from (has " + std::to_string(s.rgb.size()) + ")");
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  s.step_m.assign(s.rgb.size(), nan);
  for (size_t i = 1; i < s.rgb.size(); ++i) {
    if (s.speed_mps[i] && s.speed_mps[i - 1]) {
      s.step_m[i] = 0.5 * (*s.speed_mps[i] + *s.speed_mps[i - 1]) * (s.timestamp_s[i] - s.timestamp_s[i - 1]);
    }
  }
  return s;
}

Status AddDenseDepth(Sequence& s, const FrameSource& src) {
  const auto* raw = dynamic_cast<const KittiRawSource*>(&src);  // the synthetic drives' layout
  if (!raw || !IsDirectory(src.path() + "/" + synth_layout::kDenseDepthDir)) return Status::Ok();
  std::vector<cv::Mat> depth;
  for (size_t i = 0; i < s.rgb.size(); ++i) {
    MOVEDEPTH_ASSIGN_OR_RETURN(cv::Mat d, ReadDepthPng(synth_layout::DenseDepthPath(src.path(), raw->FrameNumber(static_cast<int>(i)))));
    cv::Mat small;
    cv::resize(d, small, cv::Size(s.rgb[i].cols, s.rgb[i].rows), 0, 0, cv::INTER_NEAREST);
    small.setTo(0, small >= 255.0);  // 65535 / 256: beyond 256 m, no depth
    depth.push_back(small);
  }
  s.depth_gt = std::move(depth);
  return Status::Ok();
}

Status SetSparseDepth(Sequence& s, const SparseDepthFrames& frames, int width, int height) {
  if (frames.size() < s.rgb.size()) {
    return InvalidArgument("sparse depth for " + std::to_string(frames.size()) + " frames, the sequence has " +
                           std::to_string(s.rgb.size()));
  }
  if (width <= 0 || height <= 0) return InvalidArgument("sparse depth: no input image size");
  s.sparse_depth.clear();
  s.mvs_points.clear();
  bool any_multi_view = false;
  for (size_t i = 0; i < s.rgb.size(); ++i) {
    cv::Mat rows[2] = {cv::Mat(0, 4, CV_32F), cv::Mat(0, 4, CV_32F)};  // tracks, multi-view only
    for (const SparseDepthPoint& q : frames[i]) {
      const float x = (q.u + 0.5f) / width * 2 - 1, y = (q.v + 0.5f) / height * 2 - 1;
      const bool usable = std::isfinite(q.depth_m) && q.depth_m > 0 && std::isfinite(q.weight) && q.weight > 0;
      if (!(x > -1 && x < 1 && y > -1 && y < 1) || !usable) continue;
      const float row[4] = {x, y, q.depth_m, q.weight};
      rows[q.multi_view_only].push_back(cv::Mat(1, 4, CV_32F, const_cast<float*>(row)));
    }
    any_multi_view = any_multi_view || rows[1].rows > 0;
    s.sparse_depth.push_back(rows[0]);
    s.mvs_points.push_back(rows[1]);
  }
  if (!any_multi_view) s.mvs_points.clear();
  return Status::Ok();
}

uint64_t Mix(uint64_t a, uint64_t b) {
  uint64_t x = a * 0x9E3779B97F4A7C15ULL ^ (b + 0x632BE59BD9B4E019ULL + (a << 6) + (a >> 2));
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ULL;
  return x ^ (x >> 29);
}

std::array<double, 6> PoseTarget(const Pose3& world_from_a, const Pose3& world_from_b, bool flip) {
  const Pose3 b_from_a = world_from_b.inverse() * world_from_a;
  const Eigen::AngleAxisd aa(b_from_a.rotation());
  Eigen::Vector3d w = aa.angle() * aa.axis();
  Eigen::Vector3d t = b_from_a.translation();
  if (flip) {  // mirror x: R -> S R S is the rotation vector -S w (a pseudovector), t -> S t
    w.y() = -w.y();
    w.z() = -w.z();
    t.x() = -t.x();
  }
  return {w.x(), w.y(), w.z(), t.x(), t.y(), t.z()};
}

namespace {

struct Jitter {
  bool on = false;
  double brightness = 1, contrast = 1, saturation = 1, hue = 0;
};

Jitter DrawJitter(std::mt19937_64& rng, double prob) {
  std::uniform_real_distribution<double> u(0, 1);
  Jitter j;
  j.on = u(rng) < prob;
  j.brightness = 0.8 + 0.4 * u(rng);
  j.contrast = 0.8 + 0.4 * u(rng);
  j.saturation = 0.8 + 0.4 * u(rng);
  j.hue = -0.1 + 0.2 * u(rng);
  return j;
}

cv::Mat ApplyJitter(const cv::Mat& rgb, const Jitter& j) {
  if (!j.on) return rgb;
  cv::Mat f;
  rgb.convertTo(f, CV_32FC3, 1.0 / 255);
  f *= j.brightness;
  cv::Mat gray;
  cv::cvtColor(cv::min(f, 1.0), gray, cv::COLOR_RGB2GRAY);
  const double m = cv::mean(gray)[0];
  f = (f - cv::Scalar::all(m)) * j.contrast + cv::Scalar::all(m);  // explicit: a bare double is deprecated for multi-channel
  f = cv::max(cv::min(f, 1.0), 0.0);
  cv::cvtColor(f, gray, cv::COLOR_RGB2GRAY);
  cv::Mat gray3;
  cv::cvtColor(gray, gray3, cv::COLOR_GRAY2RGB);
  f = f * j.saturation + gray3 * (1 - j.saturation);
  f = cv::max(cv::min(f, 1.0), 0.0);
  cv::Mat hsv;
  cv::cvtColor(f, hsv, cv::COLOR_RGB2HSV);  // H in degrees [0, 360)
  std::vector<cv::Mat> ch;
  cv::split(hsv, ch);
  ch[0] += j.hue * 360.0;
  for (int r = 0; r < ch[0].rows; ++r)
    for (int c = 0; c < ch[0].cols; ++c) {
      float& h = ch[0].at<float>(r, c);
      h = std::fmod(h + 720.0f, 360.0f);
    }
  cv::merge(ch, hsv);
  cv::cvtColor(hsv, f, cv::COLOR_HSV2RGB);
  cv::Mat out;
  f.convertTo(out, CV_8UC3, 255.0);
  return out;
}

torch::Tensor ToTensor(const cv::Mat& rgb) {
  return torch::from_blob(rgb.data, {rgb.rows, rgb.cols, 3}, torch::kUInt8).permute({2, 0, 1}).to(torch::kFloat) / 255.0f;
}

// A cached frame, mirrored left-right into a new image with `flip` (the cache stays as it is).
cv::Mat Flipped(const cv::Mat& cached, bool flip) {
  if (!flip) return cached;
  cv::Mat img;
  cv::flip(cached, img, 1);
  return img;
}

// One sample's frames into the batch lists (flipped / jittered as c says; no c = plain).
struct BatchLists {
  std::vector<torch::Tensor> raw[3], aug[4], ks, kqs, steps;  // aug[3]: the cost volume's source
  std::vector<torch::Tensor> raw_wide[2], aug_wide[2], wide_valid;  // frames -2, +2 (wide_sources)
  std::vector<float> source_m;
  std::vector<torch::Tensor> pose_a, pose_b, pose_target;  // pose supervision pairs
  std::vector<torch::Tensor> depth_gt;                      // frame 0's dense depth
  std::vector<torch::Tensor> sparse_depth;                  // frame 0's sparse depth and weight
  std::vector<torch::Tensor> mvs_points;                    // frame 0's multi-view-only points
  std::vector<torch::Tensor> geo_source, geo_step;           // geometric_source_pose (metres)
};

// Metres travelled from cached frame a to b > a: the sum of the steps between them, NaN where one
// is unknown.
double MetresBetween(const Sequence& q, int a, int b) {
  double m = q.step_m.empty() ? std::numeric_limits<double>::quiet_NaN() : 0.0;
  for (int i = a + 1; i <= b && !q.step_m.empty(); ++i) m += q.step_m[i];
  return m;
}

// The triplet (index-1, index, index+1) and, with source_gap > 0, the cost volume's source frame
// index - source_gap (flipped and jittered like the triplet).
void AddSample(BatchLists& l, const Sequence& q, int index, int source_gap, bool flip, const Jitter& shared,
               std::mt19937_64* rng, const TrainConfig* c, IntrinsicsRule rule) {
  const int frames[4] = {index - 1, index, index + 1, index - source_gap};
  const Intrinsics k = flip ? FlippedIntrinsics(q.k, rule) : q.k;
  for (int f = 0; f < (source_gap > 0 ? 4 : 3); ++f) {
    const cv::Mat img = Flipped(q.rgb[frames[f]], flip);
    const Jitter j = (!c || c->shared_color_jitter) ? shared : DrawJitter(*rng, c->color_jitter_prob);
    if (f == 3) {  // the cost volume's source: only its augmented image is used
      l.aug[f].push_back(ToTensor(j.on ? ApplyJitter(img, j) : img));
      continue;
    }
    l.raw[f].push_back(ToTensor(img));
    l.aug[f].push_back(j.on ? ToTensor(ApplyJitter(img, j)) : l.raw[f].back());
  }
  if (c && c->wide_sources) {  // frames -2 and +2 (the -1 / +1 frame where there is none, masked)
    const int n = static_cast<int>(q.rgb.size());
    const bool have[2] = {index - 2 >= 0, index + 2 < n};
    const int wide[2] = {have[0] ? index - 2 : index - 1, have[1] ? index + 2 : index + 1};
    for (int f = 0; f < 2; ++f) {
      const cv::Mat img = Flipped(q.rgb[wide[f]], flip);
      const Jitter j = c->shared_color_jitter ? shared : DrawJitter(*rng, c->color_jitter_prob);
      l.raw_wide[f].push_back(ToTensor(img));
      l.aug_wide[f].push_back(j.on ? ToTensor(ApplyJitter(img, j)) : l.raw_wide[f].back());
    }
    l.wide_valid.push_back(torch::tensor({have[0] ? 1.0f : 0.0f, have[1] ? 1.0f : 0.0f}));
  }
  l.ks.push_back(net::K4x4(k));
  l.kqs.push_back(net::K4x4(ResizedIntrinsics(k, k.width / 4, k.height / 4, rule)));
  const double m1 = MetresBetween(q, frames[0], frames[1]);
  const double p1 = MetresBetween(q, frames[1], frames[2]);
  l.steps.push_back(torch::tensor({static_cast<float>(m1), static_cast<float>(p1)}));
  if (source_gap > 0) l.source_m.push_back(static_cast<float>(MetresBetween(q, frames[3], frames[1])));
  if (c && c->mvs_depth_supervision_weight > 0) {
    if (q.depth_gt.empty()) {
      l.depth_gt.push_back(torch::zeros({1, q.k.height, q.k.width}));
    } else {
      const cv::Mat d = Flipped(q.depth_gt[index], flip);
      l.depth_gt.push_back(torch::from_blob(d.data, {1, d.rows, d.cols}, torch::kFloat).clone());
    }
  }
  auto rows_of = [&](const std::vector<cv::Mat>& per_frame) {
    if (per_frame.empty() || per_frame[index].rows == 0) return torch::zeros({0, 4});
    const cv::Mat& d = per_frame[index];
    torch::Tensor t = torch::from_blob(d.data, {d.rows, 4}, torch::kFloat).clone();
    if (flip) t.select(1, 0).neg_();
    return t;
  };
  if (c ? c->sparse_depth_weight > 0 : !q.sparse_depth.empty()) {  // plain batches: whenever there are points
    l.sparse_depth.push_back(rows_of(q.sparse_depth));
  }
  if (c && c->mvs_points_weight > 0) l.mvs_points.push_back(rows_of(q.mvs_points));
  if (c && c->geometric_source_pose) {
    const int src = source_gap > 0 ? frames[3] : frames[0];
    const double nan = std::numeric_limits<double>::quiet_NaN();
    Eigen::Matrix4d m = Eigen::Matrix4d::Constant(nan);
    double step = nan;
    const auto& w = q.world_from_cam;
    if (!w.empty() && w[index] && w[src] && w[frames[0]]) {
      m = (w[src]->inverse() * *w[index]).matrix();
      step = (w[frames[0]]->inverse() * *w[index]).translation().norm();
      if (flip) {  // mirrored images: x -> -x on both sides, F m F with F = diag(-1, 1, 1, 1)
        const Eigen::Matrix4d f = Eigen::Vector4d(-1, 1, 1, 1).asDiagonal();
        m = f * m * f;
      }
    }
    Eigen::Matrix<float, 4, 4, Eigen::RowMajor> rows = m.cast<float>();
    l.geo_source.push_back(torch::from_blob(rows.data(), {4, 4}, torch::kFloat).clone());
    l.geo_step.push_back(torch::tensor({static_cast<float>(step)}));
  }
}

// One pose-supervision pair (frames ia, ib of q, flipped and jittered like the sample) and its
// target; NaN where a ground-truth pose is missing.
void AddPosePair(BatchLists& l, const Sequence& q, int ia, int ib, bool flip, const Jitter& j) {
  l.pose_a.push_back(ToTensor(ApplyJitter(Flipped(q.rgb[ia], flip), j)));
  l.pose_b.push_back(ToTensor(ApplyJitter(Flipped(q.rgb[ib], flip), j)));
  std::array<float, 6> v;
  v.fill(std::numeric_limits<float>::quiet_NaN());
  if (!q.world_from_cam.empty() && q.world_from_cam[ia] && q.world_from_cam[ib]) {
    const std::array<double, 6> t = PoseTarget(*q.world_from_cam[ia], *q.world_from_cam[ib], flip);
    for (int i = 0; i < 6; ++i) v[i] = static_cast<float>(t[i]);
  }
  l.pose_target.push_back(torch::tensor(std::vector<float>(v.begin(), v.end())));
}

Batch Finish(BatchLists& l, torch::Device dev) {
  Batch b;
  for (int f = 0; f < 3; ++f) {
    b.raw[f] = torch::stack(l.raw[f]).to(dev);
    b.aug[f] = torch::stack(l.aug[f]).to(dev);
  }
  if (!l.wide_valid.empty()) {
    for (int f = 0; f < 2; ++f) {
      b.raw_wide[f] = torch::stack(l.raw_wide[f]).to(dev);
      b.aug_wide[f] = torch::stack(l.aug_wide[f]).to(dev);
    }
    b.wide_valid = torch::stack(l.wide_valid).to(dev);
  }
  if (!l.aug[3].empty()) {
    b.source_aug = torch::stack(l.aug[3]).to(dev);
    b.source_m = torch::tensor(l.source_m).to(dev);
  }
  b.K = torch::stack(l.ks).to(dev);
  b.invK = torch::inverse(b.K);
  b.Kq = torch::stack(l.kqs).to(dev);
  b.invKq = torch::inverse(b.Kq);
  b.step_m = torch::stack(l.steps).to(dev);
  if (!l.pose_a.empty()) {
    b.pose_a = torch::stack(l.pose_a).to(dev);
    b.pose_b = torch::stack(l.pose_b).to(dev);
    b.pose_target = torch::stack(l.pose_target).to(dev);
  }
  if (!l.depth_gt.empty()) b.depth_gt = torch::stack(l.depth_gt).to(dev);
  // Per-sample point rows padded with weight-0 rows to the batch's most: B x N x 4.
  auto padded = [&](const std::vector<torch::Tensor>& rows) {
    int64_t n = 1;
    for (const torch::Tensor& t : rows) n = std::max(n, t.size(0));
    torch::Tensor out = torch::zeros({static_cast<int64_t>(rows.size()), n, 4});
    for (size_t k = 0; k < rows.size(); ++k) out[static_cast<int64_t>(k)].narrow(0, 0, rows[k].size(0)).copy_(rows[k]);
    return out.to(dev);
  };
  if (!l.sparse_depth.empty()) b.sparse_depth = padded(l.sparse_depth);
  if (!l.mvs_points.empty()) b.mvs_points = padded(l.mvs_points);
  if (!l.geo_source.empty()) {
    b.geo_source_from_cur_m = torch::stack(l.geo_source).to(dev);
    b.geo_step_m = torch::cat(l.geo_step).to(dev);
  }
  return b;
}

}  // namespace

Batch MakeBatch(const std::vector<Sequence>& seqs, const std::vector<SampleRef>& samples, const TrainConfig& c,
                int64_t step, torch::Device dev, IntrinsicsRule rule, int rank, int world) {
  BatchLists l;
  std::uniform_real_distribution<double> u(0, 1);
  const int n = static_cast<int>(samples.size());
  const int64_t epoch_len = n;
  // Epoch permutation from the seed: the data order depends only on (seed, step). Built once per
  // epoch that this batch touches (at most two).
  int64_t perm_epoch = -1;
  std::vector<int> perm(n);
  const int64_t global = static_cast<int64_t>(c.batch_size) * world;
  for (int64_t i = static_cast<int64_t>(rank) * c.batch_size; i < static_cast<int64_t>(rank + 1) * c.batch_size; ++i) {
    const int64_t g = step * global + i;
    const int64_t epoch = g / epoch_len;
    if (epoch != perm_epoch) {
      std::iota(perm.begin(), perm.end(), 0);
      std::mt19937_64 prng(Mix(c.seed, 1000003ULL + epoch));
      std::shuffle(perm.begin(), perm.end(), prng);
      perm_epoch = epoch;
    }
    const SampleRef& s = samples[perm[g % epoch_len]];
    std::mt19937_64 rng(Mix(Mix(c.seed, step), i));
    const bool flip = u(rng) < c.flip_prob;
    const Jitter shared = DrawJitter(rng, c.color_jitter_prob);
    int source_gap = 0;  // 0: the source is frame -1, as in the spec
    if (c.max_frame_gap > 1) {  // drawn only then: a gap-1 run draws exactly what it always did
      source_gap = std::uniform_int_distribution<int>(1, std::min(c.max_frame_gap, s.index))(rng);
    }
    AddSample(l, seqs[s.seq], s.index, source_gap, flip, shared, &rng, &c, rule);
    if (c.pose_supervision_weight > 0) {  // drawn last: runs without it draw what they always did
      const Sequence& q = seqs[s.seq];
      const int hi = std::min(c.pose_supervision_max_gap, s.index);
      const int gap = std::uniform_int_distribution<int>(std::min(c.pose_supervision_min_gap, hi), hi)(rng);
      const bool reversed = c.pose_supervision_reversed && u(rng) < 0.5;
      AddPosePair(l, q, reversed ? s.index : s.index - gap, reversed ? s.index - gap : s.index, flip, shared);
    }
  }
  Batch b = Finish(l, dev);
  b.first_sample = static_cast<int64_t>(rank) * c.batch_size;
  b.global_batch = global;
  return b;
}

Batch PlainBatch(const std::vector<Sequence>& seqs, const std::vector<SampleRef>& samples, torch::Device dev,
                 IntrinsicsRule rule) {
  BatchLists l;
  for (const SampleRef& s : samples) {
    AddSample(l, seqs[s.seq], s.index, 0, false, Jitter{}, nullptr, nullptr, rule);
  }
  return Finish(l, dev);
}

torch::Tensor ComposeSteps(const torch::Tensor& far_from_near, const torch::Tensor& near_from_0) {
  return torch::matmul(far_from_near, near_from_0);
}

SparseDepthFit FitSparseDepth(const torch::Tensor& depth, const torch::Tensor& sparse_depth) {
  const int64_t bs = depth.size(0);
  const torch::Tensor grid = sparse_depth.narrow(2, 0, 2).unsqueeze(1);  // B x 1 x N x 2
  const torch::Tensor z = sparse_depth.select(2, 2), wgt = sparse_depth.select(2, 3) * (z > 0);  // B x N
  const torch::Tensor log_z = torch::log(z.clamp_min(1e-6));
  const torch::Tensor n = wgt.sum(1);
  const torch::Tensor at = F::grid_sample(depth, grid, F::GridSampleFuncOptions()
                                                           .mode(torch::kBilinear)
                                                           .padding_mode(torch::kBorder)
                                                           .align_corners(false))
                               .view({bs, -1});
  const torch::Tensor e = (torch::log(at.clamp_min(1e-6)) - log_z) * (wgt > 0);
  const torch::Tensor mean_e = (e * wgt).sum(1) / n.clamp_min(1e-6);
  const torch::Tensor shape = ((e - mean_e.unsqueeze(1)).abs() * wgt).sum(1) / n.clamp_min(1e-6);
  return {shape, mean_e, n};
}

Losses TrainingLosses(net::MoveDepthModelImpl& m, const Batch& b, const TrainConfig& c, int64_t step,
                      const SumOverRanks& sum_over_ranks) {
  const ModelProfile& p = m.profile();
  const int64_t h = p.height, w = p.width, bs = b.raw[1].size(0);
  Losses L;
  const int64_t global_bs = std::max(b.global_batch, bs);
  const double ranks = static_cast<double>(global_bs / bs);  // equal slices
  auto global_count = [&](double local) { return sum_over_ranks ? sum_over_ranks(local) : local; };
  // Pose supervision: PoseNet's raw output on the batch's pairs against the ground truth.
  auto pose_supervision = [&] {
    L.pose_supervision = L.pose_rotation_error_deg = L.pose_translation_error_m = torch::zeros({}, b.raw[1].options());
    if (c.mvs_only || c.pose_supervision_weight <= 0 || !b.pose_target.defined()) return;
    torch::Tensor pose6;
    m.PoseForward(b.pose_a, b.pose_b, false, &pose6);
    const torch::Tensor known = ~torch::isnan(b.pose_target).any(1);  // B
    const double n_known = global_count(known.sum().item<double>());
    if (n_known <= 0) return;
    const torch::Tensor target = torch::nan_to_num(b.pose_target, 0.0);
    // Degrees and metres, so that both count alike (per-frame motions: ~0.1-1 deg, ~1 m).
    const torch::Tensor err_rot = (pose6.index({Slice(), Slice(0, 3)}) - target.index({Slice(), Slice(0, 3)})).abs() * (180.0 / M_PI);
    const torch::Tensor err_tra = (p.velocity_ratio * pose6.index({Slice(), Slice(3, 6)}) - target.index({Slice(), Slice(3, 6)})).abs();
    const torch::Tensor w = known.to(pose6.scalar_type());
    const torch::Tensor rot = (err_rot.sum(1) * w).sum() * ranks / n_known;
    const torch::Tensor tra = (err_tra.sum(1) * w).sum() * ranks / n_known;
    L.pose_rotation_error_deg = rot.detach();
    L.pose_translation_error_m = tra.detach();
    L.pose_supervision = c.pose_supervision_rotation_weight * rot + c.pose_supervision_translation_weight * tra;
  };
  L.mvs_depth_supervision = L.fuse_depth_supervision = torch::zeros({}, b.raw[1].options());
  L.sparse_mono = L.sparse_mvs = L.sparse_fuse = torch::zeros({}, b.raw[1].options());
  L.points_mvs = L.points_fuse = torch::zeros({}, b.raw[1].options());
  if (c.pose_only) {  // PoseNet alone: no depth, MVS or photometric terms
    L.total = L.mono = L.mvs = L.fuse = L.mask = L.velocity = L.pose_consistency = torch::zeros({}, b.raw[1].options());
    pose_supervision();
    L.total = c.pose_supervision_weight * L.pose_supervision;
    return L;
  }
  const bool pose_alone = c.pose_photometric_only;  // DepthNet frozen, no multi-view branch
  const bool supervise_velocity = !c.mvs_only && c.velocity_weight > 0 && b.step_m.defined();
  const bool has_source = b.source_aug.defined();
  L.forward = net::TrainingForward(m, b.aug, b.Kq, b.invKq, step < c.velocity_warmup_steps,
                                   !supervise_velocity ? torch::Tensor() : has_source ? b.source_m : b.step_m.select(1, 0),
                                   has_source ? b.source_aug : torch::Tensor(), c.mvs_only, b.geo_source_from_cur_m,
                                   b.geo_step_m, pose_alone);
  const net::TrainingForwardOutputs& fw = L.forward;
  const torch::Tensor& t_m1 = fw.t_m1;
  const torch::Tensor& t_p1 = fw.t_p1;
  const std::vector<torch::Tensor>& disp = fw.disp;
  std::vector<const torch::Tensor*> targets = {&b.raw[0], &b.raw[2]};
  std::vector<torch::Tensor> transforms = {t_m1, t_p1};
  // Wide sources: frames -2 and +2, their poses composed from one-step pairs; a sample without the
  // frame gets a large error there, so the minimum never picks it.
  std::vector<torch::Tensor> unavailable = {torch::Tensor(), torch::Tensor()};
  const bool wide = c.wide_sources && b.wide_valid.defined() && !c.mvs_only;
  if (wide) {
    const torch::Tensor m2_from_m1 = m.PoseForward(b.aug_wide[0], b.aug[0], true);  // T_{-1->-2}
    const torch::Tensor p2_from_p1 = m.PoseForward(b.aug[2], b.aug_wide[1], false);  // T_{+1->+2}
    targets.push_back(&b.raw_wide[0]);
    targets.push_back(&b.raw_wide[1]);
    transforms.push_back(ComposeSteps(m2_from_m1, t_m1));
    transforms.push_back(ComposeSteps(p2_from_p1, t_p1));
    for (int f = 0; f < 2; ++f) unavailable.push_back(((1 - b.wide_valid.select(1, f)) * 1e3).view({bs, 1, 1, 1}));
    if (c.wide_sources_below_px > 0) {  // only where the one-step parallax is small
      const torch::Tensor up = F::interpolate(
          disp[0].detach(),
          F::InterpolateFuncOptions().size(std::vector<int64_t>{h, w}).mode(torch::kBilinear).align_corners(false));
      const torch::Tensor depth0 = net::DispToDepth(up, p.min_depth, p.max_depth);
      const torch::Tensor shift = torch::max(net::ReprojectionShift(depth0, b.K, b.invK, t_m1),
                                             net::ReprojectionShift(depth0, b.K, b.invK, t_p1));
      const torch::Tensor gated_off = (shift < c.wide_sources_below_px).logical_not().to(shift.scalar_type()) * 1e3;
      for (int k = 2; k < 4; ++k) unavailable[k] = unavailable[k] + gated_off;
    }
  }
  const int n_sources = static_cast<int>(targets.size());
  auto masked = [&](const torch::Tensor& pe, int k) { return unavailable[k].defined() ? pe + unavailable[k] : pe; };
  // Identity reprojection for the auto-mask (same for all scales).
  torch::Generator gen = at::detail::createCPUGenerator(Mix(c.seed, 77 + step));
  torch::Tensor id_min;
  for (int k = 0; k < n_sources; ++k) {
    const torch::Tensor pe = masked(net::Photometric(*targets[k], b.raw[1], c.ssim_weight), k);
    id_min = k == 0 ? pe : torch::min(id_min, pe);
  }
  const torch::Tensor id_loss =
      id_min + torch::randn({global_bs, 1, h, w}, gen).narrow(0, b.first_sample, bs).to(b.raw[1].device()) * 1e-5;
  L.mono = torch::zeros({}, b.raw[1].options());
  const int scales = std::clamp(c.mono_loss_scales, 1, 4);
  for (int s = 0; s < (c.mvs_only ? 0 : scales); ++s) {  // mvs_only: DepthNet is frozen
    const torch::Tensor up = F::interpolate(
        disp[s], F::InterpolateFuncOptions().size(std::vector<int64_t>{h, w}).mode(torch::kBilinear).align_corners(false));
    const torch::Tensor depth = net::DispToDepth(up, p.min_depth, p.max_depth);
    if (s == 0) L.depth_mono = depth;
    torch::Tensor r;
    for (int k = 0; k < n_sources; ++k) {
      const torch::Tensor warped = net::WarpFromSource(*targets[k], depth, b.K, b.invK, transforms[k]);
      const torch::Tensor pe = masked(net::Photometric(warped, b.raw[1], c.ssim_weight), k);
      r = k == 0 ? pe : torch::min(r, pe);
    }
    const torch::Tensor mask = (r <= id_loss).to(r.scalar_type()).detach();
    const torch::Tensor lr = (mask * r).sum() * ranks / (global_count(mask.sum().item<double>()) + 1e-7);
    const torch::Tensor img_s = s == 0 ? b.raw[1]
                                       : F::interpolate(b.raw[1], F::InterpolateFuncOptions()
                                                                      .size(std::vector<int64_t>{h >> s, w >> s})
                                                                      .mode(torch::kArea));
    const torch::Tensor ls = net::Smoothness(disp[s], img_s);
    L.mono = L.mono + lr + c.smoothness_weight * ls / std::pow(2.0, s);
  }
  L.mono = L.mono / scales;
  if (pose_alone) {  // no multi-view branch
    L.mvs = L.fuse = torch::zeros({}, L.mono.options());
    L.total = L.mono;
  } else {  // the multi-view branch's terms
    const torch::Tensor t_m1d = t_m1.detach(), t_p1d = t_p1.detach();
    const torch::Tensor dmvs = fw.mvs.depth.unsqueeze(1);
    const torch::Tensor detached[2] = {t_m1d, t_p1d};
    auto min_reprojection = [&](const torch::Tensor& depth, double ssim_w) {
      torch::Tensor r;
      for (int k = 0; k < 2; ++k) {
        const torch::Tensor warped = net::WarpFromSource(*targets[k], depth, b.K, b.invK, detached[k]);
        const torch::Tensor pe = net::Photometric(warped, b.raw[1], ssim_w);
        r = k == 0 ? pe : torch::min(r, pe);
      }
      return r.mean();
    };
    L.mvs = min_reprojection(dmvs, c.ssim_weight);
    L.fuse = min_reprojection(fw.depth_fuse, c.fuse_ssim ? c.ssim_weight : 0.0);
    L.total = L.mono + L.mvs + L.fuse;
    if (c.mvs_depth_supervision_weight > 0 && b.depth_gt.defined()) {
      // Scale-invariant log-depth L1 per sample over the pixels with depth (samples without: none).
      const torch::Tensor valid = (b.depth_gt > 0).to(dmvs.scalar_type());
      const torch::Tensor log_gt = torch::log(b.depth_gt.clamp_min(1e-6));
      const torch::Tensor n = valid.sum({1, 2, 3});
      const torch::Tensor has = (n > 0).to(dmvs.scalar_type());
      const double n_samples = global_count(has.sum().item<double>());
      auto silog_l1 = [&](const torch::Tensor& depth) {
        const torch::Tensor e = (torch::log(depth.clamp_min(1e-6)) - log_gt) * valid;
        const torch::Tensor mean_e = (e.sum({1, 2, 3}) / n.clamp_min(1.0)).view({bs, 1, 1, 1});
        const torch::Tensor per = ((e - mean_e).abs() * valid).sum({1, 2, 3}) / n.clamp_min(1.0);
        return (per * has).sum() * ranks / n_samples;
      };
      if (n_samples > 0) {
        L.mvs_depth_supervision = silog_l1(dmvs);
        L.fuse_depth_supervision = silog_l1(fw.depth_fuse);  // both depths detached: trains U
        L.total = L.total + c.mvs_depth_supervision_weight * (L.mvs_depth_supervision + L.fuse_depth_supervision);
      }
    }
    // Weighted scale-invariant log-depth L1 per sample over sparse points (B x N x 4), the depth
    // sampled bilinearly where each point is, averaged over the samples that have points (no term
    // where none has).
    struct PointTerm {
      torch::Tensor points, has;
      double n_samples = 0;
    };
    auto point_term = [&](const torch::Tensor& points) {
      PointTerm t{points, (points.select(2, 3) * (points.select(2, 2) > 0)).sum(1) > 0};
      t.n_samples = global_count(t.has.sum().item<double>());
      return t;
    };
    auto fit = [&](const PointTerm& t, const torch::Tensor& depth) {
      return (FitSparseDepth(depth, t.points).shape * t.has.to(depth.scalar_type())).sum() * ranks / t.n_samples;
    };
    if (c.sparse_depth_weight > 0 && b.sparse_depth.defined()) {
      const PointTerm t = point_term(b.sparse_depth);
      if (t.n_samples > 0) {
        if (c.sparse_depth_mono && L.depth_mono.defined()) L.sparse_mono = fit(t, L.depth_mono);
        L.sparse_mvs = fit(t, dmvs);
        L.sparse_fuse = fit(t, fw.depth_fuse);  // both depths detached: trains U
        L.total = L.total + c.sparse_depth_weight * (L.sparse_mono + L.sparse_mvs + L.sparse_fuse);
      }
    }
    if (c.mvs_points_weight > 0 && b.mvs_points.defined()) {  // the same fit, MVS and fused depths only
      const PointTerm t = point_term(b.mvs_points);
      if (t.n_samples > 0) {
        L.points_mvs = fit(t, dmvs);
        L.points_fuse = fit(t, fw.depth_fuse);  // both depths detached: trains U
        L.total = L.total + c.mvs_points_weight * (L.points_mvs + L.points_fuse);
      }
    }
  }
  L.velocity = torch::zeros({}, L.total.options());
  if (supervise_velocity) {
    // |t| is the same for a transform and its inverse: both pairs compare directly with the metres.
    // With a cost-volume source at another gap its pose is supervised too (a third column).
    std::vector<torch::Tensor> cols = {t_m1.index({Slice(), Slice(0, 3), 3}).norm(2, {1}),
                                       t_p1.index({Slice(), Slice(0, 3), 3}).norm(2, {1})};
    if (has_source) cols.push_back(fw.t_source.index({Slice(), Slice(0, 3), 3}).norm(2, {1}));
    const torch::Tensor norms = torch::stack(cols, 1);
    const torch::Tensor metres = has_source ? torch::cat({b.step_m, b.source_m.unsqueeze(1)}, 1) : b.step_m;
    const torch::Tensor known = ~torch::isnan(metres);
    const double n_known = global_count(known.sum().item<double>());  // every rank takes part
    if (known.any().item<bool>()) {
      const torch::Tensor err = (p.velocity_ratio * norms - torch::nan_to_num(metres, 0.0)).abs();
      L.velocity = err.masked_select(known).sum() * ranks / n_known;
      L.total = L.total + c.velocity_weight * L.velocity;
    }
  }
  L.pose_consistency = torch::zeros({}, L.total.options());
  if (!c.mvs_only && c.pose_consistency_weight > 0) {
    // Raw 6-vectors: (0, 0) must be zero, (0, -1) must be minus (-1, 0) (the inverse of a small
    // motion); rotation in degrees and translation in metres so both count alike.
    torch::Tensor rev, still;
    m.PoseForward(b.aug[1], b.aug[0], false, &rev);
    m.PoseForward(b.aug[1], b.aug[1], false, &still);
    const torch::Tensor unit = torch::tensor({180.0 / M_PI, 180.0 / M_PI, 180.0 / M_PI, p.velocity_ratio, p.velocity_ratio,
                                              p.velocity_ratio}, still.options());
    L.pose_consistency = ((still * unit).abs().sum(1) + ((rev + fw.pose6_m1) * unit).abs().sum(1)).mean();
    L.total = L.total + c.pose_consistency_weight * L.pose_consistency;
  }
  pose_supervision();
  L.total = L.total + c.pose_supervision_weight * L.pose_supervision;
  L.mask = torch::zeros({}, L.total.options());
  if (c.mask_loss && !pose_alone) {
    std::mt19937_64 rng(Mix(c.seed, 99991ULL + step));
    const int mh = static_cast<int>(h / 3), mw = static_cast<int>(w / 3);
    const int y0 = std::uniform_int_distribution<int>(0, static_cast<int>(h) - mh - 1)(rng);
    const int x0 = std::uniform_int_distribution<int>(0, static_cast<int>(w) - mw - 1)(rng);
    torch::Tensor keep = torch::ones({1, 1, h, w}, b.aug[1].options());
    keep.index_put_({Slice(), Slice(), Slice(y0, y0 + mh), Slice(x0, x0 + mw)}, 0);
    const torch::Tensor dq_aug =
        m.MvsForward(m.MvsEncode(b.aug[1] * keep).first, fw.context, fw.feat_prev, fw.hypotheses, b.Kq, b.invKq,
                     fw.t_source.detach(), false, false)
            .depth_quarter;
    const torch::Tensor sel = F::interpolate(keep, F::InterpolateFuncOptions().size(std::vector<int64_t>{h / 4, w / 4})
                                                       .mode(torch::kBilinear).align_corners(true)).squeeze(1) > 0;
    const torch::Tensor& dq = fw.mvs.depth_quarter;
    const torch::Tensor selb = sel.expand_as(dq);
    L.mask = F::smooth_l1_loss(dq_aug.masked_select(selb), dq.masked_select(selb));
    L.total = L.total + 100.0 * L.mask;
  }
  return L;
}

Status WriteLossCurve(const std::string& path, const std::vector<std::pair<int, double>>& pts, const std::string& label) {
  if (pts.size() < 2) return Status::Ok();
  const int W = 800, H = 400, m = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double lo = 1e30, hi = -1e30;
  for (const auto& q : pts) lo = std::min(lo, q.second), hi = std::max(hi, q.second);
  if (hi <= lo) hi = lo + 1e-6;
  const double x1 = pts.back().first, x0 = pts.front().first;
  std::vector<cv::Point> line;
  for (const auto& q : pts) {
    const double x = m + (W - 2 * m) * (q.first - x0) / std::max(1.0, x1 - x0);
    const double y = H - m - (H - 2 * m) * (q.second - lo) / (hi - lo);
    line.emplace_back(static_cast<int>(x), static_cast<int>(y));
  }
  cv::rectangle(img, cv::Point(m, m), cv::Point(W - m, H - m), cv::Scalar(180, 180, 180));
  cv::polylines(img, line, false, cv::Scalar(200, 80, 20), 2, cv::LINE_AA);
  char buf[128];
  std::snprintf(buf, sizeof(buf), "%s  %.4f .. %.4f   steps %d .. %d", label.c_str(), lo, hi, pts.front().first, pts.back().first);
  cv::putText(img, buf, cv::Point(m, m - 15), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return WriteImageAtomically(path, img);
}

// Copies every parameter and buffer of the checkpoint at `path` into `model` by name (any dtype).
Status InitWeightsFrom(const std::string& path, net::MoveDepthModelImpl& model) {
  MOVEDEPTH_ASSIGN_OR_RETURN(net::MoveDepthModel src, net::LoadCheckpoint(path));
  torch::NoGradGuard ng;
  auto copy = [&](const torch::OrderedDict<std::string, torch::Tensor>& from,
                  const torch::OrderedDict<std::string, torch::Tensor>& to) -> Status {
    for (const auto& kv : to) {
      const torch::Tensor* t = from.find(kv.key());
      if (!t) return InvalidArgument("init_weights " + path + ": has no tensor '" + kv.key() + "'");
      if (t->sizes() != kv.value().sizes()) {
        return InvalidArgument("init_weights " + path + ": tensor '" + kv.key() + "' has another shape than this profile's");
      }
      kv.value().copy_(*t);
    }
    return Status::Ok();
  };
  MOVEDEPTH_RETURN_IF_ERROR(copy(src->named_parameters(), model.named_parameters()));
  return copy(src->named_buffers(), model.named_buffers());
}

}  // namespace training
}  // namespace movedepth::net
