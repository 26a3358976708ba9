// Self-supervised training loop (spec §0, §3, §4).
#include <algorithm>
#include <chrono>
#include <cstring>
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
#include "distributed.h"
#include "losses.h"
#include "movedepth/core/console.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/parallel.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/synth_layout.h"
#include "movedepth/net/torch_runtime.h"
#include "movedepth/net/training.h"
#include "movedepth_model.h"
#include "training_internal.h"

namespace movedepth {
namespace {

using Clock = std::chrono::steady_clock;
using net::training::Batch;
using net::training::Losses;
using net::training::SampleRef;
using net::training::Sequence;

// With `dense_depth`, also the drive's dense ground-truth depth (synthetic layout) where it has it.
Result<Sequence> LoadSequence(const std::string& path, int camera, const ModelProfile& p, bool ground_truth_poses,
                              bool dense_depth) {
  FrameSourceOptions o;
  o.path = path;
  o.camera = camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> src, OpenFrameSource(o));
  Result<Sequence> s = net::training::DecodeSequence(*src, 0, src->NumFrames(), p, {}, ground_truth_poses);
  if (!s.ok()) return s.status().WithContext(path);
  if (dense_depth) MOVEDEPTH_RETURN_IF_ERROR(net::training::AddDenseDepth(*s, *src));
  return s;
}

Result<TrainSummary> RunTrainingUnguarded(const TrainConfig& c, bool resume, int max_steps_this_run, bool progress,
                                          const DistributedOptions& d);
}  // namespace

Result<TrainSummary> RunTraining(const TrainConfig& c, bool resume, int max_steps_this_run, bool progress,
                                 const DistributedOptions& d) {
  return GuardExceptions("train", [&] { return RunTrainingUnguarded(c, resume, max_steps_this_run, progress, d); });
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
      loaded[i] = LoadSequence(paths[i], c.camera, p, c.pose_supervision_weight > 0, c.mvs_depth_supervision_weight > 0);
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
  if (c.pose_supervision_weight > 0 &&
      std::all_of(seqs.begin(), seqs.end(), [](const Sequence& q) { return q.world_from_cam.empty(); })) {
    return InvalidArgument("pose_supervision_weight needs ground-truth poses (synthetic drives, KITTI raw OXTS); "
                           "none of the " + std::to_string(seqs.size()) + " training sequences has them");
  }
  if (c.mvs_depth_supervision_weight > 0 &&
      std::all_of(seqs.begin(), seqs.end(), [](const Sequence& q) { return q.depth_gt.empty(); })) {
    return InvalidArgument(std::string("mvs_depth_supervision_weight needs dense ground-truth depth (synthetic drives, ") +
                           synth_layout::kDenseDepthDir + "); none of the " + std::to_string(seqs.size()) +
                           " training sequences has it");
  }
  return d;

}

struct ModelState {
  net::MoveDepthModel model{nullptr};
  std::unique_ptr<torch::optim::Optimizer> opt;
  int64_t step = 0;
};

// Model and optimiser: fresh (seeded, optionally from init_weights) or resumed from `ckpt`.
Result<ModelState> InitModel(const TrainConfig& c, const ModelProfile& p, bool resume, const std::string& ckpt,
                             torch::Device dev) {
  torch::manual_seed(c.seed);
  net::MoveDepthModel model(p);
  int64_t step = 0;
  std::unique_ptr<torch::optim::Optimizer> opt;
  auto make_opt = [&]() {
    if (c.optimizer == "sgd") {
      opt = std::make_unique<torch::optim::SGD>(model->parameters(), torch::optim::SGDOptions(c.learning_rate));
    } else {
      opt = std::make_unique<torch::optim::Adam>(model->parameters(), torch::optim::AdamOptions(c.learning_rate));
    }
  };
  if (resume) {
    torch::serialize::InputArchive opt_state;  // the caller checked that `ckpt` exists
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
    if (!c.init_weights.empty()) MOVEDEPTH_RETURN_IF_ERROR(net::training::InitWeightsFrom(c.init_weights, *model));
    model->to(dev);
    if (c.precision == "float64") model->to(torch::kDouble);
    make_opt();
  }
  ModelState st;
  st.model = model;
  st.opt = std::move(opt);
  st.step = step;
  return st;
}

Result<TrainSummary> RunTrainingUnguarded(const TrainConfig& c, bool resume, int max_steps_this_run, bool progress,
                                          const DistributedOptions& dopt) {
  const auto t_start = Clock::now();
  Result<ModelProfile> prof = BuiltinModelProfile(c.profile);
  if (!prof.ok() && !FileExists(c.profile)) {
    return InvalidArgument("profile '" + c.profile +
                           "' is neither a built-in profile (official, paper, lite) nor a profile YAML file");
  }
  if (!prof.ok()) prof = LoadModelProfile(c.profile);
  if (!prof.ok()) return prof.status().WithContext("profile '" + c.profile + "'");
  ModelProfile p = *prof;
  ConfigureTorchThreads(c.threads);
  const bool float64 = c.precision == "float64";
  if (float64 && resume) return InvalidArgument("precision float64 is a fresh-run verification mode: --resume is not supported");
  torch::Device dev = torch::kCPU;
  if (c.device == "cuda") {
    if (!torch::cuda::is_available()) return InvalidArgument("device cuda asked for but LibTorch has no CUDA device");
    dev = torch::kCUDA;
  }
  // Rendezvous first: a rank that never joins fails every rank before minutes of decoding.
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<net::Distributed> dist, net::Distributed::Connect(dopt));
  const bool writer = dist->rank() == 0;  // only rank 0 writes checkpoints, logs and curves
  progress = progress && writer;
  struct SyncBnScope {
    explicit SyncBnScope(net::Distributed* g) { net::SetSyncBatchNormGroup(g); }
    ~SyncBnScope() { net::SetSyncBatchNormGroup(nullptr); }
  } sync_bn(c.sync_batch_norm ? dist.get() : nullptr);
  std::error_code ec;
  if (writer) std::filesystem::create_directories(c.out_dir, ec);
  if (ec) return IoError(c.out_dir + ": cannot create output folder (" + ec.message() + ")");

  MOVEDEPTH_ASSIGN_OR_RETURN(TrainingData data, LoadTrainingData(c, p));
  const std::vector<Sequence>& seqs = data.seqs;
  const std::vector<SampleRef>& samples = data.samples;

  const std::string ckpt = c.out_dir + "/last.ckpt";
  if (resume && !FileExists(ckpt)) {
    return NotFound(ckpt + ": nothing to resume from" +
                    (dist->active() ? " (rank " + std::to_string(dist->rank()) + "; --resume needs out_dir on storage every rank reads)" : ""));
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(ModelState state, InitModel(c, p, resume, ckpt, dev));
  // Tensors the forward and losses create (grids, ranges, constants) follow the default dtype
  // (the model is initialised in float32 first, so float64 starts from the same weights).
  struct DefaultDtypeScope {
    caffe2::TypeMeta saved = torch::get_default_dtype();
    explicit DefaultDtypeScope(bool f64) {
      if (f64) torch::set_default_dtype(caffe2::TypeMeta::Make<double>());
    }
    ~DefaultDtypeScope() { torch::set_default_dtype(saved); }
  } default_dtype(float64);
  net::MoveDepthModel model = state.model;
  MOVEDEPTH_RETURN_IF_ERROR(dist->Broadcast(*model));
  std::unique_ptr<torch::optim::Optimizer> opt = std::move(state.opt);
  int64_t step = state.step;
  model->train();
  if (c.mvs_only) {  // DepthNet and PoseNet frozen, their batch norm statistics too
    model->mono_encoder->eval();
    model->mono_depth->eval();
    model->pose_encoder->eval();
    model->pose->eval();
  }
  if (c.pose_photometric_only) {  // everything but PoseNet frozen, batch norm statistics too
    model->eval();
    model->pose_encoder->train();
    model->pose->train();
  }

  // Logs: the CSV is rewritten whole (atomically); a resumed run keeps earlier rows.
  const std::string csv_path = c.out_dir + "/train_log.csv";
  std::string csv =
      "step,lr,loss,mono,mvs,fuse,mask,velocity_m,seconds,pose_rotation_err_deg,pose_translation_err_m,mvs_depth_silog,fuse_depth_silog\n";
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
  if (writer) MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(c.out_dir + "/train_config.yaml", TrainConfigToYaml(c)));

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
    Batch b = net::training::MakeBatch(seqs, samples, c, s, dev, ProfileIntrinsicsRule(p), dist->rank(), dist->world());
    if (float64) {
      for (torch::Tensor* t : {&b.raw[0], &b.raw[1], &b.raw[2], &b.aug[0], &b.aug[1], &b.aug[2], &b.K, &b.invK, &b.Kq,
                               &b.invKq, &b.step_m, &b.source_aug, &b.source_m, &b.depth_gt}) {
        if (t->defined()) *t = t->to(torch::kDouble);
      }
    }
    return b;
  };
  const net::training::SumOverRanks sum_over_ranks = [&](double v) -> double {
    if (!dist->active()) return v;
    Result<double> total = dist->Sum(v);
    if (!total.ok()) throw std::runtime_error(total.status().message());
    return *total;
  };
  auto check_identical = [&]() -> Status {
    // Per-rank batch norm statistics: rank 0's are the ones kept (and written), as with PyTorch DDP.
    if (!c.sync_batch_norm) MOVEDEPTH_RETURN_IF_ERROR(dist->BroadcastBuffers(*model));
    MOVEDEPTH_RETURN_IF_ERROR(dist->CheckIdentical(*model, &sum.weights_fingerprint));
    return Status::Ok();
  };
  std::future<Batch> next_batch;
  while (step < end) {
    const double lr = c.learning_rate * std::pow(c.lr_gamma, static_cast<double>(step / c.lr_step));
    for (auto& g : opt->param_groups()) g.options().set_lr(lr);
    const Batch batch = next_batch.valid() ? next_batch.get() : make(step);
    if (c.prefetch && step + 1 < end) next_batch = std::async(std::launch::async, make, step + 1);
    const auto t_step = Clock::now();
    if (!c.sync_batch_norm) MOVEDEPTH_RETURN_IF_ERROR(dist->BroadcastBuffers(*model));
    Losses L;
    double loss = 0;
    // A collective that fails inside the forward or backward (sync batch norm, the masked means)
    // throws; it becomes an error naming the lost rank.
    try {
      L = net::training::TrainingLosses(*model, batch, c, step, sum_over_ranks);
      MOVEDEPTH_ASSIGN_OR_RETURN(loss, dist->Mean(L.total.item<double>()));
      if (!std::isfinite(loss)) {
        return InvalidArgument("training loss became non-finite at step " + std::to_string(step) +
                               "; stopped, the last good checkpoint is " + (FileExists(ckpt) ? ckpt : "(none yet)"));
      }
      opt->zero_grad();
      L.total.backward();
    } catch (const std::exception& e) {
      if (!dist->active()) throw;
      return dist->Failure("step " + std::to_string(step), e.what());
    }
    const auto t_reduce = Clock::now();
    MOVEDEPTH_RETURN_IF_ERROR(dist->AverageGradients(*model));
    if (dist->active()) sum.allreduce_seconds += std::chrono::duration<double>(Clock::now() - t_reduce).count();
    opt->step();
    ++step;
    ++sum.steps_this_run;
    sum.step_seconds += std::chrono::duration<double>(Clock::now() - t_step).count();
    sum.last_loss = loss;
    if (writer && (step % c.log_every == 0 || step == end)) {
      char row[256];
      std::snprintf(row, sizeof(row), "%lld,%.6g,%.6f,%.6f,%.6f,%.6f,%.6f,%.4f,%.1f,%.4f,%.4f,%.4f,%.4f\n", static_cast<long long>(step),
                    lr, loss, L.mono.item<double>(), L.mvs.item<double>(), L.fuse.item<double>(), L.mask.item<double>(),
                    L.velocity.item<double>(), std::chrono::duration<double>(Clock::now() - t_start).count(),
                    L.pose_rotation_error_deg.item<double>(), L.pose_translation_error_m.item<double>(),
                    L.mvs_depth_supervision.item<double>(), L.fuse_depth_supervision.item<double>());
      csv += row;
      curve.push_back({static_cast<int>(step), loss});
      MOVEDEPTH_RETURN_IF_ERROR(WriteFileAtomically(csv_path, csv));
      if (progress) {
        const double el = bar.ElapsedSeconds();
        const double rate = el > 0 ? (step - first) / el : 0;
        char extra[160] = "";
        if (c.pose_consistency_weight > 0) {
          std::snprintf(extra, sizeof(extra), " pose consistency %.4f", L.pose_consistency.item<double>());
        }
        if (c.pose_supervision_weight > 0) {
          std::snprintf(extra + std::strlen(extra), sizeof(extra) - std::strlen(extra), " pose err %.3f deg %.3f m",
                        L.pose_rotation_error_deg.item<double>(), L.pose_translation_error_m.item<double>());
        }
        if (c.mvs_depth_supervision_weight > 0) {
          std::snprintf(extra + std::strlen(extra), sizeof(extra) - std::strlen(extra), " depth vs truth mvs %.4f fused %.4f",
                        L.mvs_depth_supervision.item<double>(), L.fuse_depth_supervision.item<double>());
        }
        std::fprintf(Console(), "[train] step %lld/%d  loss %.4f (mono %.4f mvs %.4f fuse %.4f%s)  %.2f it/s  ETA %.0f s\n",
                     static_cast<long long>(step), c.steps, loss, L.mono.item<double>(), L.mvs.item<double>(),
                     L.fuse.item<double>(), extra, rate, rate > 0 ? (end - step) / rate : 0.0);
      }
    }
    if (step % c.checkpoint_every == 0 || step == end) {
      MOVEDEPTH_RETURN_IF_ERROR(check_identical());  // every rank, before rank 0 writes
      if (writer) {
        MOVEDEPTH_RETURN_IF_ERROR(save());
        MOVEDEPTH_RETURN_IF_ERROR(net::training::WriteLossCurve(c.out_dir + "/loss_curve.png", curve));
        sum.checkpoint = ckpt;
      }
    }
  }
  if (step >= c.steps && writer) {
    model->eval();
    MOVEDEPTH_RETURN_IF_ERROR(net::SaveCheckpoint(c.out_dir + "/model.ckpt", *model, true));
  }
  MOVEDEPTH_RETURN_IF_ERROR(check_identical());
  MOVEDEPTH_RETURN_IF_ERROR(dist->Barrier());  // rank 0's files are complete when any rank returns
  sum.rank = dist->rank();
  sum.world_size = dist->world();
  sum.steps_done = static_cast<int>(step);
  sum.seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  return sum;
}

}  // namespace

}  // namespace movedepth
