// Adaptation to one video (adaptation.h): the trainer's data path and losses on the video's own
// frames, held-out triplets choosing the kept weights.
#include "movedepth/net/adaptation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "checkpoint.h"
#include "movedepth/core/console.h"
#include "movedepth/core/file_util.h"
#include "movedepth/net/torch_runtime.h"
#include "training_internal.h"

namespace movedepth {
namespace {

using Clock = std::chrono::steady_clock;
using net::training::Batch;
using net::training::Losses;
using net::training::SampleRef;
using net::training::Sequence;

double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? std::nan("") : s / v.size();
}

// Median over consecutive pairs of the mean absolute grey difference (0..1).
double MedianImageChange(const Sequence& s) {
  std::vector<double> d;
  cv::Mat prev;
  for (const cv::Mat& rgb : s.rgb) {
    cv::Mat g;
    cv::cvtColor(rgb, g, cv::COLOR_RGB2GRAY);
    g.convertTo(g, CV_32F, 1.0 / 255);
    if (!prev.empty()) d.push_back(cv::mean(cv::abs(g - prev))[0]);
    prev = g;
  }
  return Median(d);
}

// Per held-out triplet: loss terms, depth median, |t|, metric |t| / (v dt).
struct HeldOutRaw {
  HeldOutFigures figures;
  std::vector<double> depth_medians, translations, steps_m;
};

// figures.velocity_error_m: mean |reference_mpu |t| - v dt| over the triplets with a known speed.
void SetVelocityError(HeldOutRaw& r, double reference_mpu) {
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < r.steps_m.size(); ++i) {
    if (std::isfinite(r.steps_m[i]) && r.steps_m[i] > 0.05) sum += std::abs(reference_mpu * r.translations[i] - r.steps_m[i]), ++n;
  }
  if (n > 0) r.figures.velocity_error_m = sum / n;
}

// The steps' modes: everything trains, PoseNet's batch norm frozen where asked for
// (AdaptOptions::freeze_pose_batch_norm).
void SetAdaptationTrainMode(net::MoveDepthModelImpl& model, bool freeze_pose_batch_norm) {
  model.train();
  if (freeze_pose_batch_norm) {
    model.pose_encoder->eval();
    model.pose->eval();
  }
}

// Eval mode while it lives; then the model and each of its modules as they were.
class EvalScope {
 public:
  explicit EvalScope(net::MoveDepthModelImpl& model) : model_(model), was_training_(model.is_training()) {
    for (const auto& child : model.children()) modes_.emplace_back(child, child->is_training());
    model.eval();
  }
  ~EvalScope() {
    model_.train(was_training_);
    for (const auto& [child, training] : modes_) child->train(training);
  }
  EvalScope(const EvalScope&) = delete;
  EvalScope& operator=(const EvalScope&) = delete;

 private:
  net::MoveDepthModelImpl& model_;
  bool was_training_;
  std::vector<std::pair<std::shared_ptr<torch::nn::Module>, bool>> modes_;
};

HeldOutRaw EvaluateHeldOut(net::MoveDepthModelImpl& model, const std::vector<Sequence>& seqs,
                           const std::vector<SampleRef>& held_out, const TrainConfig& train_c) {
  torch::NoGradGuard ng;
  TrainConfig c = train_c;
  c.mono_loss_scales = 4;  // one yardstick, whatever the training steps use
  c.sparse_depth_weight = 0;  // the held-out points are scored apart (track_*), not in the loss
  EvalScope eval_mode(model);
  const ModelProfile& p = model.profile();
  HeldOutRaw r;
  double loss = 0, photo = 0;
  std::vector<double> mpu, track_fused, track_mono, track_log_scale;
  const size_t chunk = 4;
  for (size_t a = 0; a < held_out.size(); a += chunk) {
    const std::vector<SampleRef> part(held_out.begin() + a, held_out.begin() + std::min(held_out.size(), a + chunk));
    const Batch b = net::training::PlainBatch(seqs, part, torch::kCPU, ProfileIntrinsicsRule(p));
    const Losses L = net::training::TrainingLosses(model, b, c, /*step=*/1 << 30);
    const double n = static_cast<double>(part.size());
    loss += L.total.item<double>() * n;
    photo += (L.mono + L.mvs + L.fuse).item<double>() * n;
    const torch::Tensor depth = std::get<0>(L.forward.depth_fuse.flatten(1).median(1));
    const torch::Tensor t = L.forward.t_m1.index({torch::indexing::Slice(), torch::indexing::Slice(0, 3), 3}).norm(2, {1});
    for (int64_t i = 0; i < depth.size(0); ++i) {
      r.depth_medians.push_back(depth[i].item<double>());
      r.translations.push_back(t[i].item<double>());
      const double m = b.step_m[i][0].item<double>();
      r.steps_m.push_back(m);
      if (std::isfinite(m) && m > 0.05 && r.translations.back() > 0) mpu.push_back(m / r.translations.back());
    }
    if (b.sparse_depth.defined()) {  // the held-out frames' triangulated points
      const net::training::SparseDepthFit ff = net::training::FitSparseDepth(L.forward.depth_fuse, b.sparse_depth);
      const net::training::SparseDepthFit fm = net::training::FitSparseDepth(L.depth_mono, b.sparse_depth);
      const torch::Tensor counts = (b.sparse_depth.select(2, 3) > 0).sum(1);
      for (int64_t i = 0; i < counts.size(0); ++i) {
        if (counts[i].item<int64_t>() < 3) continue;  // the error after the best scale needs a few points
        r.figures.track_points += static_cast<int>(counts[i].item<int64_t>());
        track_fused.push_back(ff.shape[i].item<double>());
        track_mono.push_back(fm.shape[i].item<double>());
        track_log_scale.push_back(ff.log_scale[i].item<double>());
      }
    }
  }
  const double n = static_cast<double>(held_out.size());
  r.figures.loss = loss / n;
  r.figures.photometric = photo / n;
  r.figures.depth_median = Median(r.depth_medians);
  r.figures.translation = Median(r.translations);
  if (!mpu.empty()) {
    const double med = Median(mpu);
    std::vector<double> dev;
    for (double v : mpu) dev.push_back(std::abs(v - med));
    r.figures.metres_per_unit = med;
    r.figures.metres_per_unit_spread = Median(dev) / med;
  }
  if (!track_fused.empty()) {
    r.figures.track_error_fused = Mean(track_fused);
    r.figures.track_error_mono = Mean(track_mono);
    if (r.figures.metres_per_unit) {
      r.figures.track_scale = *r.figures.metres_per_unit * std::exp(Median(track_log_scale));
    }
  }
  return r;
}

// Parameters and buffers, cloned (the kept weights) or copied back.
std::vector<torch::Tensor> Snapshot(net::MoveDepthModelImpl& m) {
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> s;
  for (const auto& t : m.parameters()) s.push_back(t.detach().clone());
  for (const auto& t : m.buffers()) s.push_back(t.detach().clone());
  return s;
}

void Restore(net::MoveDepthModelImpl& m, const std::vector<torch::Tensor>& s) {
  torch::NoGradGuard ng;
  size_t i = 0;
  for (auto& t : m.parameters()) t.copy_(s[i++]);
  for (auto& t : m.buffers()) t.copy_(s[i++]);
}

// The moving average of Snapshot's tensors: avg = decay avg + (1 - decay) x, floating tensors only
// (integer buffers such as batch-norm step counts take the current value).
void UpdateAverage(std::vector<torch::Tensor>& avg, net::MoveDepthModelImpl& m, double decay) {
  torch::NoGradGuard ng;
  size_t i = 0;
  auto update = [&](const torch::Tensor& t) {
    torch::Tensor& a = avg[i++];
    if (a.is_floating_point()) {
      a.mul_(decay).add_(t.detach(), 1.0 - decay);
    } else {
      a.copy_(t.detach());
    }
  };
  for (const auto& t : m.parameters()) update(t);
  for (const auto& t : m.buffers()) update(t);
}

std::string Fixed(double v, int digits = 4) {
  char b[64];
  std::snprintf(b, sizeof(b), "%.*f", digits, v);
  return b;
}

Result<AdaptReport> AdaptUnguarded(const std::string& base_checkpoint, FrameSource& source, int first, int end,
                                   const SpeedAtTime& speed_at, const AdaptOptions& o, const AdaptFiles& files,
                                   bool progress, const SparseDepthFrames* sparse,
                                   const std::vector<std::optional<Pose3>>* poses) {
  const auto t0 = Clock::now();
  MOVEDEPTH_RETURN_IF_ERROR(o.Validate("adapt"));
  if (files.checkpoint.empty()) return InvalidArgument("adapt: no output checkpoint path");
  ConfigureTorchThreads(o.threads);
  MOVEDEPTH_ASSIGN_OR_RETURN(net::MoveDepthModel model, net::LoadCheckpoint(base_checkpoint));
  const ModelProfile& p = model->profile();
  AdaptReport rep;
  rep.metres_per_unit = p.velocity_ratio;
  const double p0_velocity_ratio = p.velocity_ratio;
  end = std::min(end, source.NumFrames());
  rep.frames = std::max(0, end - first);
  if (rep.frames < 3) {
    rep.skipped_reason = "the input has " + std::to_string(rep.frames) + " frames; adaptation needs at least 3";
    return rep;
  }
  if (progress) std::fprintf(Console(), "[adapt] decoding %d frames at %dx%d\n", rep.frames, p.width, p.height);
  Result<Sequence> decoded = net::training::DecodeSequence(source, first, end, p, speed_at);
  if (!decoded.ok()) return decoded.status().WithContext(source.path());
  std::vector<Sequence> seqs;
  seqs.push_back(std::move(decoded).value());
  if (o.UsesPrePass() && sparse) {
    const size_t n_lists = std::min<size_t>(sparse->size(), seqs[0].rgb.size());
    const SparseDepthFrames part(sparse->begin(), sparse->begin() + n_lists);
    MOVEDEPTH_RETURN_IF_ERROR(net::training::SetSparseDepth(seqs[0], part, source.intrinsics().width,
                                                            source.intrinsics().height)
                                  .WithContext("adapt: sparse depth"));
    for (const cv::Mat& d : seqs[0].sparse_depth) {
      rep.sparse_depth_points += d.rows;
      rep.sparse_depth_frames += d.rows > 0;
    }
    for (const cv::Mat& d : seqs[0].mvs_points) {
      rep.flow_points += d.rows;
      rep.flow_points_frames += d.rows > 0;
    }
  }
  if ((o.pose_weight > 0 || o.geometric_source_pose) && poses) {
    seqs[0].world_from_cam.assign(poses->begin(), poses->begin() + std::min(poses->size(), seqs[0].rgb.size()));
    seqs[0].world_from_cam.resize(seqs[0].rgb.size());
    int posed = 0;
    for (const auto& q : seqs[0].world_from_cam) posed += q.has_value();
    if (o.pose_weight > 0) rep.pose_supervised_frames = posed;
    if (o.geometric_source_pose) rep.geometric_source_frames = posed;
  }
  if (o.geometric_source_pose && rep.geometric_source_frames < 2) {
    rep.notes.push_back("adapt.geometric_source_pose is set but the pre-pass gave no trajectory: PoseNet's pose warps");
  }
  if (o.pose_weight > 0 && rep.pose_supervised_frames < 2) {
    rep.notes.push_back("adapt.pose_weight is set but the pre-pass gave no trajectory: pose supervision is off");
  }
  const Sequence& seq = seqs[0];

  // What the input can teach.
  int with_speed = 0;
  std::vector<double> speeds;
  for (const auto& v : seq.speed_mps) {
    if (v) ++with_speed, speeds.push_back(std::abs(*v));
  }
  rep.speed_coverage = static_cast<double>(with_speed) / seq.rgb.size();
  if (with_speed > 0 && rep.speed_coverage < o.min_speed_coverage) {
    rep.skipped_reason = "the speed is known for " + std::to_string(with_speed) + " of " +
                         std::to_string(seq.rgb.size()) + " frames (below min_speed_coverage " +
                         Fixed(o.min_speed_coverage, 2) + "): the speed log does not cover the video";
    return rep;
  }
  if (with_speed > 0 && Median(speeds) < o.min_speed_mps) {
    rep.skipped_reason = "the camera is (nearly) static: median speed " + Fixed(Median(speeds), 2) + " m/s";
    return rep;
  }
  const double change = MedianImageChange(seq);
  if (change < o.min_image_change) {
    rep.skipped_reason = "the video is (nearly) static: median change between frames " + Fixed(change, 4) +
                         " (below min_image_change " + Fixed(o.min_image_change, 4) + ")";
    return rep;
  }
  rep.velocity_supervised = with_speed > 0 && o.velocity_weight > 0;
  if (rep.velocity_supervised && p.velocity_rule != VelocityRule::kPaper) {
    rep.velocity_supervised = false;
    rep.notes.push_back("velocity supervision needs the paper velocity rule; profile " + p.name + " has the official one");
  }

  // Train / held-out split of the triplets.
  std::vector<SampleRef> train, held_out;
  const int n = static_cast<int>(seq.rgb.size());
  for (int i = 1; i + 1 < n; ++i) (i % o.holdout_every == o.holdout_every / 2 ? held_out : train).push_back({0, i});
  if (held_out.empty() && !train.empty()) held_out.push_back(train.back()), train.pop_back();
  if (static_cast<int>(train.size()) < 1) {
    rep.skipped_reason = "too few frames to hold some out (" + std::to_string(n) + " frames)";
    return rep;
  }
  rep.train_samples = static_cast<int>(train.size());
  rep.held_out_samples = static_cast<int>(held_out.size());

  TrainConfig c;
  c.profile = p.name;
  c.batch_size = o.batch_size;
  c.learning_rate = o.learning_rate;
  c.seed = static_cast<uint64_t>(o.seed);
  c.threads = o.threads;
  c.velocity_weight = 0.0;
  c.mono_loss_scales = o.mono_scales;
  c.smoothness_weight = o.smoothness_weight;
  c.max_frame_gap = o.max_frame_gap;
  c.wide_sources = o.wide_sources;
  c.wide_sources_below_px = o.wide_sources_below_px;
  c.flip_prob = o.flip_prob;
  c.color_jitter_prob = o.color_jitter_prob;
  const bool sparse_wanted = rep.sparse_depth_points > 0 && o.sparse_depth_weight > 0;
  rep.sparse_depth_supervised = sparse_wanted && (with_speed > 0 || !o.sparse_depth_needs_speed);
  if (rep.sparse_depth_supervised) c.sparse_depth_weight = o.sparse_depth_weight;
  rep.flow_points_supervised = rep.flow_points > 0 && o.flow_points_weight > 0 &&
                               (with_speed > 0 || !o.sparse_depth_needs_speed);
  if (rep.flow_points_supervised) c.mvs_points_weight = o.flow_points_weight;
  c.geometric_source_pose = rep.geometric_source_frames >= 2;
  if (o.flow_points_weight > 0 && rep.flow_points == 0) {
    rep.notes.push_back("adapt.flow_points_weight is set but no optical-flow point reached the frames: the term is off");
  } else if (o.flow_points_weight > 0 && !rep.flow_points_supervised) {
    rep.notes.push_back("no speed: the optical-flow points' term is off (adapt.sparse_depth_needs_speed)");
  }
  if (sparse_wanted && !rep.sparse_depth_supervised) {
    rep.notes.push_back("no speed: the sparse depth term is off (adapt.sparse_depth_needs_speed); the camera height "
                        "sets the scale, and the term's change to the depth's shape moves it");
  }
  if (rep.pose_supervised_frames >= 2) {  // MakeBatch draws the pairs; the translation part waits (loss_c)
    c.pose_supervision_weight = o.pose_weight;
    c.pose_supervision_rotation_weight = o.pose_rotation_weight;
    c.pose_supervision_max_gap = o.pose_max_gap;
    c.pose_supervision_min_gap = 1;         // the pairs the photometric losses and the cost volume use:
    c.pose_supervision_reversed = false;    // forward in time, never a frame with itself
    c.pose_supervision_translation_weight = 0.0;
  }
  c.sparse_depth_mono = o.sparse_depth_mono;
  if (o.sparse_depth_weight > 0 && sparse && rep.sparse_depth_points == 0) {
    rep.notes.push_back(
        "adapt.sparse_depth_weight is set but no triangulated point reached the frames: the term is off");
  }

  torch::manual_seed(o.seed);
  SetAdaptationTrainMode(*model, o.freeze_pose_batch_norm);
  // The speed's scale is measured on a third of the training triplets and the held-out ones: the
  // model's own metres per unit (median of v dt / |t|).
  std::vector<SampleRef> probe = held_out;
  for (size_t i = 0; i < train.size(); i += 3) probe.push_back(train[i]);
  auto probe_scale = [&]() { return EvaluateHeldOut(*model, seqs, probe, c).figures.metres_per_unit; };
  const std::optional<double> base_mpu = rep.velocity_supervised ? probe_scale() : std::nullopt;
  if (rep.velocity_supervised && !base_mpu) {
    rep.velocity_supervised = false;
    rep.notes.push_back("no triplet with a known speed above 0.05 m per frame: velocity supervision off");
  }
  // bfloat16 convolutions only where the CPU computes them natively (elsewhere oneDNN emulates
  // them, slower than float32).
  const bool bf16 = o.bf16 && __builtin_cpu_supports("avx512bf16");
  if (o.bf16 && !bf16) rep.notes.push_back("adapt.bf16: this CPU has no AVX512-BF16; the steps ran in float32");
  // The velocity term starts after velocity_start x steps of photometric adaptation, at the scale
  // the model has then: held at the base model's scale, depth and pose whose units disagree would
  // have to be fixed by moving the depth alone (measured on KITTI: mono AbsRel 0.26 instead of 0.16).
  const int velocity_from = rep.velocity_supervised ? static_cast<int>(std::lround(o.velocity_start * o.steps)) : -1;
  TrainConfig loss_c = c;  // the prefetch thread reads `c`; the velocity term switches on in loss_c
  HeldOutRaw base = EvaluateHeldOut(*model, seqs, held_out, loss_c);
  rep.held_out_curve.push_back({0, base.figures.photometric});
  std::vector<torch::Tensor> best = Snapshot(*model);
  const double base_tail = model->profile().disparity_linear_above;
  if (o.disparity_linear_above > 0) model->set_disparity_linear_above(o.disparity_linear_above);
  // The kept weights: the lowest score (the held-out photometric loss; with select_by tracks the
  // track error) among the checks that beat the base's photometric loss and agree with the held-out
  // tracks within track_tolerance of the base (track_check).
  std::optional<double> base_track = o.track_check ? base.figures.track_error_fused : std::nullopt;
  if (base_track && !std::isfinite(*base_track)) base_track.reset();
  const bool by_tracks = o.select_by == AdaptSelection::kTracks && base_track;
  const double inf = std::numeric_limits<double>::infinity();
  auto score = [&](const HeldOutFigures& f) { return by_tracks ? f.track_error_fused.value_or(inf) : f.photometric; };
  double best_score = by_tracks ? inf : base.figures.photometric;
  int track_rejected = 0;
  // Whether the check's weights become the kept ones (the caller stores them).
  auto keep = [&](const HeldOutFigures& f) {
    if (!(f.photometric < base.figures.photometric) || !(score(f) < best_score)) return false;
    if (base_track && !(f.track_error_fused.value_or(0.0) <= (1.0 + o.track_tolerance) * *base_track)) {
      ++track_rejected;
      return false;
    }
    best_score = score(f);
    return true;
  };
  if (o.select_by == AdaptSelection::kTracks && !by_tracks) {
    rep.notes.push_back(!o.track_check ? "adapt.select_by tracks needs adapt.track_check; chosen by the photometric loss"
                                       : "adapt.select_by tracks: no usable triangulated points in the held-out "
                                         "frames; chosen by the photometric loss");
  }
  if (progress) {
    const std::string vs = !rep.velocity_supervised ? "off" : "from step " + std::to_string(velocity_from);
    std::fprintf(Console(), "[adapt] %d training / %d held-out triplets; velocity supervision %s; held-out loss %.4f\n",
                 rep.train_samples, rep.held_out_samples, vs.c_str(), base.figures.photometric);
    if (base.figures.track_error_fused) {
      std::fprintf(Console(), "[adapt] held-out tracks: %d points, fused depth error %.4f (scale-invariant log)\n",
                   base.figures.track_points, *base.figures.track_error_fused);
    }
  }

  std::unique_ptr<torch::optim::Adam> optimizer = net::training::AdaptationOptimizer(*model, o);
  torch::optim::Adam& opt = *optimizer;
  const IntrinsicsRule rule = ProfileIntrinsicsRule(p);
  auto make = [&](int64_t s) {
    UseConfiguredTorchThreads();
    return net::training::MakeBatch(seqs, train, c, s, torch::kCPU, rule);
  };
  std::string csv =
      "step,loss,mono,mvs,fuse,velocity_m,sparse_mono,sparse_mvs,sparse_fuse,pose_rotation_deg,pose_translation_m,"
      "held_out_loss,held_out_average,"
      "held_out_track,held_out_average_track,seconds,points_mvs,points_fuse\n";
  const bool averaging = o.ema_decay > 0;
  std::vector<torch::Tensor> average = averaging ? Snapshot(*model) : std::vector<torch::Tensor>();
  const auto t_train = Clock::now();
  std::future<Batch> next;
  int64_t step = 0;
  bool out_of_time = false;
  while (step < o.steps) {
    if (step == velocity_from) {
      const std::optional<double> mpu = step == 0 ? base_mpu : probe_scale();  // no training yet: the base's
      if (mpu) {
        rep.metres_per_unit = *mpu;
        model->set_velocity_ratio(*mpu);
        loss_c.velocity_weight = o.velocity_weight;
        loss_c.pose_supervision_translation_weight = o.pose_translation_weight;  // metres agree with the units now
        if (progress) std::fprintf(Console(), "[adapt] velocity supervision from step %lld at %.2f m per unit\n", static_cast<long long>(step), *mpu);
      }
    }
    const Batch batch = next.valid() ? next.get() : make(step);
    if (step + 1 < o.steps) next = std::async(std::launch::async, make, step + 1);
    model->set_bf16_autocast(bf16);
    const Losses L = net::training::TrainingLosses(*model, batch, loss_c, step);
    const double loss = L.total.item<double>();
    if (!std::isfinite(loss)) {
      rep.notes.push_back("the training loss became non-finite at step " + std::to_string(step) +
                          "; stopped there (the kept weights are from before)");
      break;
    }
    net::training::SetAdaptationLearningRate(opt, o, step);  // adapt.lr_schedule, PoseNet's scale
    opt.zero_grad();
    L.total.backward();
    model->set_bf16_autocast(false);  // held-out checks and inference in float32
    opt.step();
    ++step;
    if (averaging) UpdateAverage(average, *model, std::min(o.ema_decay, (1.0 + step) / (10.0 + step)));
    out_of_time = o.max_minutes > 0 && Seconds(t_train) >= 60.0 * o.max_minutes;
    const bool last = step == o.steps || out_of_time;
    std::string held = "", held_average = "", held_track = "", held_average_track = "";
    auto track_text = [](const HeldOutFigures& f) { return f.track_error_fused ? Fixed(*f.track_error_fused, 5) : ""; };
    if (step % o.validate_every == 0 || last) {
      const HeldOutRaw h = EvaluateHeldOut(*model, seqs, held_out, loss_c);
      rep.held_out_curve.push_back({static_cast<int>(step), h.figures.photometric});
      held = Fixed(h.figures.photometric, 6);
      held_track = track_text(h.figures);
      if (!(averaging && o.select_average_only) && keep(h.figures)) {
        best = Snapshot(*model);
        rep.best_step = static_cast<int>(step);
        rep.best_is_average = false;
      }
      if (averaging) {
        // The average in the model for its check, the current weights back afterwards.
        const std::vector<torch::Tensor> current = Snapshot(*model);
        Restore(*model, average);
        const HeldOutRaw ha = EvaluateHeldOut(*model, seqs, held_out, loss_c);
        Restore(*model, current);
        rep.held_out_average_curve.push_back({static_cast<int>(step), ha.figures.photometric});
        held_average = Fixed(ha.figures.photometric, 6);
        held_average_track = track_text(ha.figures);
        if (keep(ha.figures)) {
          best = average;  // Snapshot's layout; `average` keeps changing in place, so a copy
          for (torch::Tensor& t : best) t = t.clone();
          rep.best_step = static_cast<int>(step);
          rep.best_is_average = true;
        }
      }
    }
    if (step % 10 == 0 || last || !held.empty()) {
      char row[400];
      std::snprintf(row, sizeof(row), "%lld,%.6f,%.6f,%.6f,%.6f,%.4f,%.5f,%.5f,%.5f,%.5f,%.5f,%s,%s,%s,%s,%.1f,%.5f,%.5f\n",
                    static_cast<long long>(step), loss, L.mono.item<double>(), L.mvs.item<double>(),
                    L.fuse.item<double>(), L.velocity.item<double>(), L.sparse_mono.item<double>(),
                    L.sparse_mvs.item<double>(), L.sparse_fuse.item<double>(),
                    L.pose_rotation_error_deg.item<double>(), L.pose_translation_error_m.item<double>(),
                    held.c_str(), held_average.c_str(),
                    held_track.c_str(), held_average_track.c_str(), Seconds(t_train), L.points_mvs.item<double>(),
                    L.points_fuse.item<double>());
      csv += row;
      rep.loss_curve.push_back({static_cast<int>(step), loss});
      if (progress) {
        const double rate = step / std::max(1e-9, Seconds(t_train));
        std::fprintf(Console(), "[adapt] step %lld/%d  loss %.4f  velocity err %.3f m  %s%s  %.2f s/step  ETA %.0f s\n",
                     static_cast<long long>(step), o.steps, loss, L.velocity.item<double>(),
                     held.empty() ? "" : "held-out ", held.c_str(), 1.0 / rate, (o.steps - step) / rate);
      }
    }
    if (out_of_time) break;
  }
  if (next.valid()) next.wait();
  model->set_bf16_autocast(false);
  rep.steps = static_cast<int>(step);
  rep.train_seconds = Seconds(t_train);
  if (out_of_time && step < o.steps) {
    rep.notes.push_back("stopped by max_minutes " + Fixed(o.max_minutes, 2) + " after " + std::to_string(step) +
                        " of " + std::to_string(o.steps) + " steps");
  }

  Restore(*model, best);
  if (rep.best_step == 0) model->set_disparity_linear_above(base_tail);  // the base model as it was
  // Weights from a check at or before the velocity term's start were trained and scored without
  // it (the term switches on at the start of the step after that check): re-scored the same way.
  const bool kept_unsupervised = rep.best_step <= velocity_from || rep.best_step == 0;
  if (kept_unsupervised) model->set_velocity_ratio(p0_velocity_ratio);
  HeldOutRaw kept = rep.best_step == 0 ? base : EvaluateHeldOut(*model, seqs, held_out, kept_unsupervised ? c : loss_c);
  if (with_speed > 0) {
    // Both against one scale: the kept model's where it was supervised, else the base model's.
    if (!(rep.velocity_supervised && !kept_unsupervised)) {
      const HeldOutRaw pr = EvaluateHeldOut(*model, seqs, probe, c);
      if (pr.figures.metres_per_unit) rep.metres_per_unit = *pr.figures.metres_per_unit;
    }
    SetVelocityError(base, rep.metres_per_unit);
    SetVelocityError(kept, rep.metres_per_unit);
  }
  rep.before = base.figures;
  rep.after = kept.figures;
  if (rep.best_step == 0) {
    rep.rolled_back = true;
    rep.rollback_reason = track_rejected > 0 ? "every check that beat the base model's held-out photometric loss " +
                                                   Fixed(base.figures.photometric) +
                                                   " agreed worse with the held-out tracks (fused depth error above " +
                                                   Fixed((1.0 + o.track_tolerance) * base_track.value_or(0.0)) +
                                                   "): the base weights are kept"
                                             : "no check beat the base model's held-out photometric loss " +
                                                   Fixed(base.figures.photometric) + ": the base weights are kept";
  }
  if (track_rejected > 0) {
    rep.track_rejected_checks = track_rejected;
    rep.notes.push_back(std::to_string(track_rejected) +
                        " check(s) had a lower held-out photometric loss but agreed worse with the held-out tracks "
                        "than the base model (beyond adapt.track_tolerance): not kept");
  }
  rep.adapted = !rep.rolled_back;
  std::vector<double> dr, tr;
  for (size_t i = 0; i < base.depth_medians.size(); ++i) {
    if (base.depth_medians[i] > 0) dr.push_back(kept.depth_medians[i] / base.depth_medians[i]);
    if (base.translations[i] > 0) tr.push_back(kept.translations[i] / base.translations[i]);
  }
  rep.depth_scale_change = dr.empty() ? 1.0 : Median(dr);
  rep.translation_scale_change = tr.empty() ? 1.0 : Median(tr);
  if (rep.adapted && std::abs(rep.depth_scale_change - 1) > 0.05) {
    rep.notes.push_back("the depth scale changed x" + Fixed(rep.depth_scale_change, 3) +
                        (rep.velocity_supervised ? " (the pose's scale is held by the speed; depth follows it)"
                                                 : " with no speed to hold it; the reconstruction rescales by the camera height"));
  }
  if (rep.velocity_supervised && rep.before.metres_per_unit_spread && rep.after.metres_per_unit_spread &&
      *rep.after.metres_per_unit_spread > *rep.before.metres_per_unit_spread) {
    rep.notes.push_back("PoseNet's translation follows the speed less well on held-out frames (spread " +
                        Fixed(*rep.before.metres_per_unit_spread, 3) + " -> " +
                        Fixed(*rep.after.metres_per_unit_spread, 3) + ")");
  }
  model->eval();
  MOVEDEPTH_RETURN_IF_ERROR(net::SaveCheckpoint(files.checkpoint, *model, /*half=*/false));
  if (!files.log_csv.empty()) MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(files.log_csv, csv));
  if (!files.loss_curve.empty()) {
    MOVEDEPTH_RETURN_IF_ERROR(net::training::WriteLossCurve(files.loss_curve, rep.loss_curve, "adaptation loss"));
  }
  rep.seconds = Seconds(t0);
  return rep;
}

}  // namespace

Result<AdaptReport> AdaptModel(const std::string& base_checkpoint, FrameSource& source, int first, int end,
                               const SpeedAtTime& speed_at, const AdaptOptions& options, const AdaptFiles& files,
                               bool progress, const SparseDepthFrames* sparse_depth,
                               const std::vector<std::optional<Pose3>>* poses) {
  return GuardExceptions("adapt", [&] {
    return AdaptUnguarded(base_checkpoint, source, first, end, speed_at, options, files, progress, sparse_depth, poses);
  });
}

namespace net::training {

std::unique_ptr<torch::optim::Adam> AdaptationOptimizer(MoveDepthModelImpl& model, const AdaptOptions& o) {
  std::vector<torch::Tensor> pose_params, other_params;
  for (const auto& kv : model.named_parameters()) {
    (kv.key().rfind("pose", 0) == 0 ? pose_params : other_params).push_back(kv.value());
  }
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(other_params, std::make_unique<torch::optim::AdamOptions>(o.learning_rate));
  groups.emplace_back(pose_params,
                      std::make_unique<torch::optim::AdamOptions>(o.learning_rate * o.pose_learning_rate_scale));
  return std::make_unique<torch::optim::Adam>(std::move(groups), torch::optim::AdamOptions(o.learning_rate));
}

void SetAdaptationLearningRate(torch::optim::Adam& opt, const AdaptOptions& o, int64_t step) {
  for (size_t g = 0; g < opt.param_groups().size(); ++g) {
    const double scale = g == 1 ? o.pose_learning_rate_scale : 1.0;
    static_cast<torch::optim::AdamOptions&>(opt.param_groups()[g].options()).lr(o.LearningRateAt(step) * scale);
  }
}

}  // namespace net::training
}  // namespace movedepth
