// Self-supervised training loop (spec §0, §3, §4).
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <map>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>
#include <sstream>

#include "checkpoint.h"
#include "losses.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/parallel.h"
#include "movedepth/core/progress.h"
#include "movedepth/net/torch_runtime.h"
#include "movedepth/net/training.h"
#include "movedepth_model.h"
#include "training_forward.h"

namespace movedepth {
namespace {

namespace F = torch::nn::functional;
using torch::indexing::Slice;
using Clock = std::chrono::steady_clock;

struct Sequence {
  std::string path;
  std::vector<cv::Mat> rgb;  // CV_8UC3 RGB at the network size
  Intrinsics k;              // at the network size
};

struct SampleRef {
  int seq, index;  // centre frame; index-1 and index+1 exist
};

Result<Sequence> LoadSequence(const std::string& path, int camera, const ModelProfile& p) {
  FrameSourceOptions o;
  o.path = path;
  o.camera = camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> src, OpenFrameSource(o));
  Sequence s;
  s.path = path;
  s.k = NetworkIntrinsics(src->intrinsics(), p);
  for (int i = 0; i < src->NumFrames(); ++i) {
    MOVEDEPTH_ASSIGN_OR_RETURN(Frame f, src->Read(i));
    cv::Mat small, rgb;
    cv::resize(f.image, small, cv::Size(p.width, p.height), 0, 0, cv::INTER_AREA);
    cv::cvtColor(small, rgb, cv::COLOR_BGR2RGB);
    s.rgb.push_back(rgb);
  }
  if (s.rgb.size() < 3) return InvalidArgument(path + ": a training sequence needs at least 3 frames");
  return s;
}

uint64_t Mix(uint64_t a, uint64_t b) {
  uint64_t x = a * 0x9E3779B97F4A7C15ULL ^ (b + 0x632BE59BD9B4E019ULL + (a << 6) + (a >> 2));
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ULL;
  return x ^ (x >> 29);
}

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

struct Batch {
  torch::Tensor raw[3], aug[3];  // frames -1, 0, +1: B x 3 x H x W
  torch::Tensor K, invK, Kq, invKq;
};

Batch MakeBatch(const std::vector<Sequence>& seqs, const std::vector<SampleRef>& samples, const TrainConfig& c,
                int64_t step, torch::Device dev, IntrinsicsRule rule) {
  Batch b;
  std::vector<torch::Tensor> raw[3], aug[3], ks, kqs;
  std::uniform_real_distribution<double> u(0, 1);
  const int n = static_cast<int>(samples.size());
  const int64_t epoch_len = n;
  // Epoch permutation from the seed: the data order depends only on (seed, step). Built once per
  // epoch that this batch touches (at most two).
  int64_t perm_epoch = -1;
  std::vector<int> perm(n);
  for (int i = 0; i < c.batch_size; ++i) {
    const int64_t g = step * c.batch_size + i;
    const int64_t epoch = g / epoch_len;
    if (epoch != perm_epoch) {
      std::iota(perm.begin(), perm.end(), 0);
      std::mt19937_64 prng(Mix(c.seed, 1000003ULL + epoch));
      std::shuffle(perm.begin(), perm.end(), prng);
      perm_epoch = epoch;
    }
    const SampleRef& s = samples[perm[g % epoch_len]];
    const Sequence& q = seqs[s.seq];
    std::mt19937_64 rng(Mix(Mix(c.seed, step), i));
    const bool flip = u(rng) < c.flip_prob;
    const Jitter shared = DrawJitter(rng, c.color_jitter_prob);
    const Intrinsics k = flip ? FlippedIntrinsics(q.k, rule) : q.k;
    for (int f = 0; f < 3; ++f) {
      // Flip into a new image: the cached frame must stay as it is.
      cv::Mat img;
      if (flip) {
        cv::flip(q.rgb[s.index - 1 + f], img, 1);
      } else {
        img = q.rgb[s.index - 1 + f];
      }
      const Jitter j = c.shared_color_jitter ? shared : DrawJitter(rng, c.color_jitter_prob);
      raw[f].push_back(ToTensor(img));
      aug[f].push_back(ToTensor(ApplyJitter(img, j)));
    }
    ks.push_back(net::K4x4(k));
    kqs.push_back(net::K4x4(ResizedIntrinsics(k, k.width / 4, k.height / 4, rule)));
  }
  for (int f = 0; f < 3; ++f) {
    b.raw[f] = torch::stack(raw[f]).to(dev);
    b.aug[f] = torch::stack(aug[f]).to(dev);
  }
  b.K = torch::stack(ks).to(dev);
  b.invK = torch::inverse(b.K);
  b.Kq = torch::stack(kqs).to(dev);
  b.invKq = torch::inverse(b.Kq);
  return b;
}

struct Losses {
  torch::Tensor total, mono, mvs, fuse, mask;
};

}  // namespace

namespace net {

TrainingForwardOutputs TrainingForward(MoveDepthModelImpl& m, const torch::Tensor frames[3], const torch::Tensor& Kq,
                                       const torch::Tensor& invKq, bool velocity_warmup) {
  const ModelProfile& p = m.profile();
  TrainingForwardOutputs o;
  // Poses: T_{0->-1} (inverted) and T_{0->+1}.
  o.t_m1 = m.PoseForward(frames[0], frames[1], true);
  o.t_p1 = m.PoseForward(frames[1], frames[2], false);
  o.disp = m.MonoForward(frames[1]);
  {
    // MVS branch: detached prior and pose.
    torch::NoGradGuard ng;
    const torch::Tensor v = m.VelocityFromPose(o.t_m1.detach());
    o.hypotheses =
        m.Hypotheses(m.Prior(o.disp[2]), v, velocity_warmup ? std::optional<double>(p.depth_bin_fac) : std::nullopt);
  }
  std::tie(o.feat_cur, o.context) = m.MvsEncode(frames[1]);
  o.feat_prev = m.MvsEncode(frames[0]).first;
  o.mvs = m.MvsForward(o.feat_cur, o.context, o.feat_prev, o.hypotheses, Kq, invKq, o.t_m1.detach(), false);
  o.depth_mono = DispToDepth(o.disp[0], p.min_depth, p.max_depth).detach();
  o.depth_fuse = o.mvs.uncertainty_full * o.depth_mono + (1 - o.mvs.uncertainty_full) * o.mvs.depth.unsqueeze(1).detach();
  return o;
}

}  // namespace net

namespace {

Losses TrainingLosses(net::MoveDepthModelImpl& m, const Batch& b, const TrainConfig& c, int64_t step) {
  const ModelProfile& p = m.profile();
  const int64_t h = p.height, w = p.width, bs = b.raw[1].size(0);
  Losses L;
  const net::TrainingForwardOutputs fw = net::TrainingForward(m, b.aug, b.Kq, b.invKq, step < c.velocity_warmup_steps);
  const torch::Tensor& t_m1 = fw.t_m1;
  const torch::Tensor& t_p1 = fw.t_p1;
  const std::vector<torch::Tensor>& disp = fw.disp;
  const torch::Tensor* targets[2] = {&b.raw[0], &b.raw[2]};
  const torch::Tensor transforms[2] = {t_m1, t_p1};
  // Identity reprojection for the auto-mask (same for all scales).
  torch::Generator gen = at::detail::createCPUGenerator(Mix(c.seed, 77 + step));
  const torch::Tensor id_loss =
      torch::min(net::Photometric(b.raw[0], b.raw[1], c.ssim_weight), net::Photometric(b.raw[2], b.raw[1], c.ssim_weight)) +
      torch::randn({bs, 1, h, w}, gen).to(b.raw[1].device()) * 1e-5;
  L.mono = torch::zeros({}, b.raw[1].options());
  for (int s = 0; s < 4; ++s) {
    const torch::Tensor up = F::interpolate(
        disp[s], F::InterpolateFuncOptions().size(std::vector<int64_t>{h, w}).mode(torch::kBilinear).align_corners(false));
    const torch::Tensor depth = net::DispToDepth(up, p.min_depth, p.max_depth);
    torch::Tensor r;
    for (int k = 0; k < 2; ++k) {
      const torch::Tensor warped = net::WarpFromSource(*targets[k], depth, b.K, b.invK, transforms[k]);
      const torch::Tensor pe = net::Photometric(warped, b.raw[1], c.ssim_weight);
      r = k == 0 ? pe : torch::min(r, pe);
    }
    const torch::Tensor mask = (r <= id_loss).to(r.scalar_type()).detach();
    const torch::Tensor lr = (mask * r).sum() / (mask.sum() + 1e-7);
    const torch::Tensor img_s = s == 0 ? b.raw[1]
                                       : F::interpolate(b.raw[1], F::InterpolateFuncOptions()
                                                                      .size(std::vector<int64_t>{h >> s, w >> s})
                                                                      .mode(torch::kArea));
    const torch::Tensor ls = net::Smoothness(disp[s], img_s);
    L.mono = L.mono + lr + c.smoothness_weight * ls / std::pow(2.0, s);
  }
  L.mono = L.mono / 4;

  const torch::Tensor& hyp = fw.hypotheses;
  const torch::Tensor t_m1d = t_m1.detach(), t_p1d = t_p1.detach();
  const torch::Tensor& dq = fw.mvs.depth_quarter;
  const torch::Tensor dmvs = fw.mvs.depth.unsqueeze(1);
  const torch::Tensor detached[2] = {t_m1d, t_p1d};
  auto min_reprojection = [&](const torch::Tensor& depth, double ssim_w) {
    torch::Tensor r;
    for (int k = 0; k < 2; ++k) {
      const torch::Tensor pe = net::Photometric(net::WarpFromSource(*targets[k], depth, b.K, b.invK, detached[k]), b.raw[1], ssim_w);
      r = k == 0 ? pe : torch::min(r, pe);
    }
    return r.mean();
  };
  L.mvs = min_reprojection(dmvs, c.ssim_weight);
  L.fuse = min_reprojection(fw.depth_fuse, c.fuse_ssim ? c.ssim_weight : 0.0);
  L.total = L.mono + L.mvs + L.fuse;
  L.mask = torch::zeros({}, L.total.options());
  if (c.mask_loss) {
    std::mt19937_64 rng(Mix(c.seed, 99991ULL + step));
    const int mh = static_cast<int>(h / 3), mw = static_cast<int>(w / 3);
    const int y0 = std::uniform_int_distribution<int>(0, static_cast<int>(h) - mh - 1)(rng);
    const int x0 = std::uniform_int_distribution<int>(0, static_cast<int>(w) - mw - 1)(rng);
    torch::Tensor keep = torch::ones({1, 1, h, w}, b.aug[1].options());
    keep.index_put_({Slice(), Slice(), Slice(y0, y0 + mh), Slice(x0, x0 + mw)}, 0);
    const torch::Tensor dq_aug =
        m.MvsForward(m.MvsEncode(b.aug[1] * keep).first, fw.context, fw.feat_prev, hyp, b.Kq, b.invKq, t_m1d, false, false)
            .depth_quarter;
    const torch::Tensor sel = F::interpolate(keep, F::InterpolateFuncOptions().size(std::vector<int64_t>{h / 4, w / 4})
                                                       .mode(torch::kBilinear).align_corners(true)).squeeze(1) > 0;
    const torch::Tensor selb = sel.expand_as(dq);
    L.mask = F::smooth_l1_loss(dq_aug.masked_select(selb), dq.masked_select(selb));
    L.total = L.total + 100.0 * L.mask;
  }
  return L;
}

Status WriteLossCurve(const std::string& path, const std::vector<std::pair<int, double>>& pts) {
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
  std::snprintf(buf, sizeof(buf), "total loss  %.4f .. %.4f   steps %d .. %d", lo, hi, pts.front().first, pts.back().first);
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

}  // namespace

namespace {
Result<TrainSummary> RunTrainingUnguarded(const TrainConfig& c, bool resume, int max_steps_this_run, bool progress);
}  // namespace

Result<TrainSummary> RunTraining(const TrainConfig& c, bool resume, int max_steps_this_run, bool progress) {
  return GuardExceptions("train", [&] { return RunTrainingUnguarded(c, resume, max_steps_this_run, progress); });
}

namespace {

struct TrainingData {
  std::vector<Sequence> seqs;
  std::vector<SampleRef> samples;
};

// Every sequence (and the split's frames) decoded once into the cache, `loader_threads` at a time.
Result<TrainingData> LoadTrainingData(const TrainConfig& c, const ModelProfile& p) {
  // Data, cached once.
  std::vector<std::string> paths = c.sequences;
  std::vector<std::vector<int>> wanted;  // per sequence: centre frame indices from the split (empty = all)
  if (!c.split_file.empty()) {
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<SplitEntry> split, ReadSplitFile(c.split_file));
    std::map<std::string, int> index;
    for (const SplitEntry& e : split) {
      const std::string folder = c.split_root + "/" + e.folder;
      if (!index.count(folder)) {
        index[folder] = static_cast<int>(paths.size());
        paths.push_back(folder);
      }
    }
    wanted.resize(paths.size());
    for (const SplitEntry& e : split) wanted[index[c.split_root + "/" + e.folder]].push_back(e.frame);
  }
  wanted.resize(paths.size());
  // Decode every sequence into the cache, `loader_threads` at a time; errors in sequence order.
  std::vector<std::optional<Result<Sequence>>> loaded(paths.size());
  ParallelFor(paths.size(), c.loader_threads, [&](size_t i) {
    try {
      loaded[i] = LoadSequence(paths[i], c.camera, p);
    } catch (const std::exception& e) {
      loaded[i] = Result<Sequence>(IoError(paths[i] + ": loading failed: " + e.what()));
    }
  });
  TrainingData d;
  std::vector<Sequence>& seqs = d.seqs;
  std::vector<SampleRef>& samples = d.samples;
  for (size_t i = 0; i < paths.size(); ++i) {
    MOVEDEPTH_ASSIGN_OR_RETURN(Sequence s, std::move(*loaded[i]));
    const int n = static_cast<int>(s.rgb.size());
    if (wanted[i].empty()) {
      for (int f = 1; f + 1 < n; ++f) samples.push_back({static_cast<int>(i), f});
    } else {
      for (int f : wanted[i]) {
        if (f < 1 || f + 1 >= n) {
          return InvalidArgument(c.split_file + ": frame " + std::to_string(f) + " of " + paths[i] +
                                 " has no neighbour frames (the sequence has " + std::to_string(n) + ")");
        }
        samples.push_back({static_cast<int>(i), f});
      }
    }
    seqs.push_back(std::move(s));
  }
  if (samples.empty()) return InvalidArgument("no training samples");
  return d;

}

struct ModelState {
  net::MoveDepthModel model{nullptr};
  std::unique_ptr<torch::optim::Adam> opt;
  int64_t step = 0;
};

// Model and optimiser: fresh (seeded, optionally from init_weights) or resumed from `ckpt`.
Result<ModelState> InitModel(const TrainConfig& c, const ModelProfile& p, bool resume, const std::string& ckpt,
                             torch::Device dev) {
  torch::manual_seed(c.seed);
  net::MoveDepthModel model(p);
  int64_t step = 0;
  std::unique_ptr<torch::optim::Adam> opt;
  auto make_opt = [&]() {
    opt = std::make_unique<torch::optim::Adam>(model->parameters(), torch::optim::AdamOptions(c.learning_rate));
  };
  if (resume) {
    if (!FileExists(ckpt)) return NotFound(ckpt + ": nothing to resume from");
    torch::serialize::InputArchive opt_state;
    int64_t saved_step = -1;
    MOVEDEPTH_ASSIGN_OR_RETURN(model, net::LoadCheckpoint(ckpt, p.name, [&](torch::serialize::InputArchive& a) -> Status {
      c10::IValue s;
      if (!a.try_read("train/step", s) || !s.isInt()) return ParseError(ckpt + ": not a training checkpoint (no step)");
      saved_step = s.toInt();
      if (!a.try_read("train/optimizer", opt_state)) return ParseError(ckpt + ": no optimiser state");
      return Status::Ok();
    }));
    model->to(dev);
    make_opt();
    try {
      opt->load(opt_state);
    } catch (const c10::Error& e) {
      return ParseError(ckpt + ": optimiser state does not match the model");
    }
    step = saved_step;
  } else {
    if (!c.init_weights.empty()) MOVEDEPTH_RETURN_IF_ERROR(InitWeightsFrom(c.init_weights, *model));
    model->to(dev);
    make_opt();
  }
  ModelState st;
  st.model = model;
  st.opt = std::move(opt);
  st.step = step;
  return st;
}

Result<TrainSummary> RunTrainingUnguarded(const TrainConfig& c, bool resume, int max_steps_this_run, bool progress) {
  const auto t_start = Clock::now();
  Result<ModelProfile> prof = BuiltinModelProfile(c.profile);
  if (!prof.ok()) prof = LoadModelProfile(c.profile);
  if (!prof.ok()) return prof.status().WithContext("profile '" + c.profile + "'");
  ModelProfile p = *prof;
  ConfigureTorchThreads(c.threads);
  torch::Device dev = torch::kCPU;
  if (c.device == "cuda") {
    if (!torch::cuda::is_available()) return InvalidArgument("device cuda asked for but LibTorch has no CUDA device");
    dev = torch::kCUDA;
  }
  std::error_code ec;
  std::filesystem::create_directories(c.out_dir, ec);
  if (ec) return IoError(c.out_dir + ": cannot create output folder (" + ec.message() + ")");

  MOVEDEPTH_ASSIGN_OR_RETURN(TrainingData data, LoadTrainingData(c, p));
  const std::vector<Sequence>& seqs = data.seqs;
  const std::vector<SampleRef>& samples = data.samples;

  const std::string ckpt = c.out_dir + "/last.ckpt";
  MOVEDEPTH_ASSIGN_OR_RETURN(ModelState state, InitModel(c, p, resume, ckpt, dev));
  net::MoveDepthModel model = state.model;
  std::unique_ptr<torch::optim::Adam> opt = std::move(state.opt);
  int64_t step = state.step;
  model->train();

  // Logs: the CSV is rewritten whole (atomically); a resumed run keeps earlier rows.
  const std::string csv_path = c.out_dir + "/train_log.csv";
  std::string csv = "step,lr,loss,mono,mvs,fuse,mask,seconds\n";
  std::vector<std::pair<int, double>> curve;
  if (resume && FileExists(csv_path)) {
    std::ifstream in(csv_path);
    std::string line;
    csv.clear();
    while (std::getline(in, line)) {
      int st = 0;
      double lr = 0, loss = 0;
      if (std::sscanf(line.c_str(), "%d,%lf,%lf", &st, &lr, &loss) == 3 && st > step) continue;  // after the checkpoint
      csv += line + "\n";
      if (std::sscanf(line.c_str(), "%d,%lf,%lf", &st, &lr, &loss) == 3) curve.push_back({st, loss});
    }
  }
  MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(c.out_dir + "/train_config.yaml", TrainConfigToYaml(c)));

  TrainSummary sum;
  const int64_t end = max_steps_this_run > 0 ? std::min<int64_t>(c.steps, step + max_steps_this_run) : c.steps;
  Progress bar("train", static_cast<int>(end - step), "steps", 5.0);
  bar.set_enabled(progress);
  const int64_t first = step;
  auto save = [&]() -> Status {
    return net::SaveCheckpoint(ckpt, *model, false, "training", [&](torch::serialize::OutputArchive& a) {
      a.write("train/step", c10::IValue(step));
      torch::serialize::OutputArchive o;
      opt->save(o);
      a.write("train/optimizer", o);
      a.write("train/config", c10::IValue(TrainConfigToYaml(c)));
    });
  };
  // The next batch is built on a background thread while this step runs (a pure function of step).
  auto make = [&](int64_t s) {
    UseConfiguredTorchThreads();  // once per thread: a fresh (OpenMP) thread would otherwise use every core
    return MakeBatch(seqs, samples, c, s, dev, ProfileIntrinsicsRule(p));
  };
  std::future<Batch> next_batch;
  while (step < end) {
    const double lr = c.learning_rate * std::pow(c.lr_gamma, static_cast<double>(step / c.lr_step));
    for (auto& g : opt->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
    const Batch batch = next_batch.valid() ? next_batch.get() : make(step);
    if (c.prefetch && step + 1 < end) next_batch = std::async(std::launch::async, make, step + 1);
    const Losses L = TrainingLosses(*model, batch, c, step);
    const double loss = L.total.item<double>();
    if (!std::isfinite(loss)) {
      return InvalidArgument("training loss became non-finite at step " + std::to_string(step) +
                             "; stopped, the last good checkpoint is " + (FileExists(ckpt) ? ckpt : "(none yet)"));
    }
    opt->zero_grad();
    L.total.backward();
    opt->step();
    ++step;
    sum.last_loss = loss;
    if (step % c.log_every == 0 || step == end) {
      char row[256];
      std::snprintf(row, sizeof(row), "%lld,%.6g,%.6f,%.6f,%.6f,%.6f,%.6f,%.1f\n", static_cast<long long>(step), lr, loss,
                    L.mono.item<double>(), L.mvs.item<double>(), L.fuse.item<double>(), L.mask.item<double>(),
                    std::chrono::duration<double>(Clock::now() - t_start).count());
      csv += row;
      curve.push_back({static_cast<int>(step), loss});
      MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(csv_path, csv));
      if (progress) {
        const double el = bar.ElapsedSeconds();
        const double rate = el > 0 ? (step - first) / el : 0;
        std::fprintf(stderr, "[train] step %lld/%d  loss %.4f (mono %.4f mvs %.4f fuse %.4f)  %.2f it/s  ETA %.0f s\n",
                     static_cast<long long>(step), c.steps, loss, L.mono.item<double>(), L.mvs.item<double>(),
                     L.fuse.item<double>(), rate, rate > 0 ? (end - step) / rate : 0.0);
      }
    }
    if (step % c.checkpoint_every == 0 || step == end) {
      MOVEDEPTH_RETURN_IF_ERROR(save());
      MOVEDEPTH_RETURN_IF_ERROR(WriteLossCurve(c.out_dir + "/loss_curve.png", curve));
      sum.checkpoint = ckpt;
    }
  }
  if (step >= c.steps) {
    model->eval();
    MOVEDEPTH_RETURN_IF_ERROR(net::SaveCheckpoint(c.out_dir + "/model.ckpt", *model, true));
  }
  sum.steps_done = static_cast<int>(step);
  sum.seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  return sum;
}

}  // namespace

}  // namespace movedepth
