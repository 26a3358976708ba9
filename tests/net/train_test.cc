// Training: a tiny run decreases nothing in particular but must be exactly resumable, write its
// logs, and reject bad inputs with clear errors.
#include <gtest/gtest.h>
#include <minizip/unzip.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <set>

#include "movedepth/core/frame_source.h"
#include "movedepth/core/model_profile.h"
#include "movedepth/net/depth_estimator.h"
#include "movedepth/net/training.h"
#include "movedepth/viz/synthetic_world.h"
#include "checkpoint.h"
#include "training_internal.h"
#include "test_util.h"
#include "tiny_training_data.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

// A tiny profile and two short synthetic sequences.
struct Tiny {
  TempDir dir;
  TrainConfig config;
  Tiny() {
    config.sequences = testing::WriteTinyTrainingData(dir);
    config.profile = dir / "tiny.yaml";
    config.batch_size = 2;
    config.steps = 4;
    config.lr_step = 3;
    config.checkpoint_every = 2;
    config.log_every = 1;
    config.threads = 2;
    config.mask_loss = true;
    config.velocity_warmup_steps = 1;
  }
};

std::vector<float> Weights(const std::string& ckpt) {
  auto est = DepthEstimator::Load(ckpt);
  EXPECT_TRUE(est.ok()) << est.status().message();
  cv::Mat img(64, 128, CV_8UC3);
  cv::RNG rng(7);  // fixed: the same input for every checkpoint compared
  rng.fill(img, cv::RNG::UNIFORM, 0, 255);
  auto r = (*est)->Estimate(&img, img, Intrinsics{74, 123, 63.5, 31.5, 128, 64});
  EXPECT_TRUE(r.ok());
  return std::vector<float>(r->depth_fused.begin<float>(), r->depth_fused.end<float>());
}

TEST(Train, InterruptedAndResumedEqualsUninterrupted) {
  Tiny t;
  TrainConfig a = t.config;
  a.out_dir = t.dir / "a";
  auto full = RunTraining(a, false, 0, false);
  ASSERT_TRUE(full.ok()) << full.status().message();
  EXPECT_EQ(full->steps_done, 4);
  TrainConfig a2 = t.config;
  a2.out_dir = t.dir / "a2";
  a2.prefetch = false;     // one loader thread, no prefetching: the same result
  a2.loader_threads = 1;
  auto again = RunTraining(a2, false, 0, false);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(full->last_loss, again->last_loss) << "training is not deterministic";
  TrainConfig b = t.config;
  b.out_dir = t.dir / "b";
  auto first = RunTraining(b, false, 2, false);
  ASSERT_TRUE(first.ok()) << first.status().message();
  EXPECT_EQ(first->steps_done, 2);
  auto second = RunTraining(b, true, 0, false);
  ASSERT_TRUE(second.ok()) << second.status().message();
  EXPECT_EQ(second->steps_done, 4);
  EXPECT_EQ(Weights(a.out_dir + "/last.ckpt"), Weights(b.out_dir + "/last.ckpt"));
  EXPECT_EQ(full->last_loss, second->last_loss);

  for (const char* f : {"/train_log.csv", "/loss_curve.png", "/model.ckpt", "/train_config.yaml"}) {
    EXPECT_TRUE(std::filesystem::exists(b.out_dir + f)) << f;
  }
  std::ifstream csv(b.out_dir + "/train_log.csv");
  int lines = 0;
  for (std::string l; std::getline(csv, l);) ++lines;
  EXPECT_EQ(lines, 5);  // header + 4 steps, none duplicated by the resume
}

// Largest |a - b| over every parameter of two checkpoints of the same architecture.
double MaxParameterDifference(const std::string& a, const std::string& b) {
  auto ma = net::LoadCheckpoint(a), mb = net::LoadCheckpoint(b);
  EXPECT_TRUE(ma.ok() && mb.ok());
  if (!ma.ok() || !mb.ok()) return 1e9;
  const auto pb = (*mb)->named_parameters();
  double d = 0;
  for (const auto& kv : (*ma)->named_parameters()) {
    d = std::max(d, (kv.value().to(torch::kFloat) - pb[kv.key()].to(torch::kFloat)).abs().max().item<double>());
  }
  return d;
}

// init_weights starts a run from another checkpoint, here one with 8 bins into a 16-bin profile
// (no tensor shape depends on the bin count). With a vanishing learning rate the one-step
// result keeps the source's parameters (up to float16 storage), unlike a fresh start.
TEST(Train, InitWeightsFinetunesAcrossBinCounts) {
  Tiny t;
  TrainConfig a = t.config;
  a.out_dir = t.dir / "a";
  ASSERT_TRUE(RunTraining(a, false, 0, false).ok());
  WriteText(t.dir / "tiny16.yaml",
            "base: lite\nname: tiny16\nwidth: 128\nheight: 64\nencoder_width: 0.125\ndecoder_width: 0.25\n"
            "num_bins: 16\nnum_groups: 4\nfpn_base: 4\nreg3d_base: 4\n");
  TrainConfig c = t.config;
  c.profile = t.dir / "tiny16.yaml";
  c.steps = 1;
  c.learning_rate = 1e-12;
  c.velocity_warmup_steps = 0;
  c.seed = 7;  // a fresh model unlike the source's own initialisation
  TrainConfig fresh = c;
  c.init_weights = a.out_dir + "/model.ckpt";
  c.out_dir = t.dir / "ft";
  fresh.out_dir = t.dir / "fresh";
  ASSERT_TRUE(RunTraining(fresh, false, 0, false).ok());
  auto ft = RunTraining(c, false, 0, false);
  ASSERT_TRUE(ft.ok()) << ft.status().message();
  const double d_ft = MaxParameterDifference(c.out_dir + "/model.ckpt", a.out_dir + "/model.ckpt");
  const double d_fresh = MaxParameterDifference(fresh.out_dir + "/model.ckpt", a.out_dir + "/model.ckpt");
  std::printf("largest parameter difference to the source: fine-tuned %.2e, fresh %.2e\n", d_ft, d_fresh);
  EXPECT_LT(d_ft, 1e-6);  // both float16 copies of the same numbers
  EXPECT_GT(d_fresh, 0.01);
  // Weights of another shape, and a missing file, are errors naming the tensor / the file.
  auto lite = DepthEstimator::Create(BuiltinModelProfile("lite").value(), 1);
  ASSERT_TRUE((*lite)->Save(t.dir / "lite.ckpt").ok());
  c.init_weights = t.dir / "lite.ckpt";
  c.out_dir = t.dir / "ft2";
  auto bad = RunTraining(c, false, 0, false);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("has another shape"), std::string::npos) << bad.status().message();
  c.init_weights = t.dir / "none.ckpt";
  auto missing = RunTraining(c, false, 0, false);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("none.ckpt"), std::string::npos) << missing.status().message();
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Offset in the file of the middle of its largest entry's data (minizip; 0 if none). The middle of
// the file can fall on a zip header, whose damage is reported otherwise than a CRC failure.
size_t MiddleOfLargestEntry(const std::string& zip_path) {
  unzFile z = unzOpen64(zip_path.c_str());
  if (!z) return 0;
  size_t best = 0;
  ZPOS64_T best_size = 0;
  for (int r = unzGoToFirstFile(z); r == UNZ_OK; r = unzGoToNextFile(z)) {
    unz_file_info64 info;
    if (unzGetCurrentFileInfo64(z, &info, nullptr, 0, nullptr, 0, nullptr, 0) != UNZ_OK) break;
    if (info.uncompressed_size <= best_size || unzOpenCurrentFile(z) != UNZ_OK) continue;
    best = static_cast<size_t>(unzGetCurrentFileZStreamPos64(z) + info.uncompressed_size / 2);
    best_size = info.uncompressed_size;
    unzCloseCurrentFile(z);
  }
  unzClose(z);
  return best;
}

// A corrupt checkpoint is refused: flipped bytes by the zip CRC (the entry is named), NaN weights by
// name; `train --resume` on a corrupt last.ckpt refuses and leaves the file as it was.
TEST(Train, CorruptCheckpointsAreRefused) {
  Tiny t;
  TrainConfig c = t.config;
  c.out_dir = t.dir / "run";
  c.steps = 2;
  ASSERT_TRUE(RunTraining(c, false, 0, false).ok());
  const std::string ckpt = c.out_dir + "/last.ckpt";
  ASSERT_TRUE(net::LoadCheckpoint(ckpt).ok());
  std::string bytes = Slurp(ckpt);
  // Flip bytes in the middle of the largest tensor's data, keeping the size. (The middle of the file
  // once fell on a header in the suite: "an entry of the archive cannot be read".)
  const size_t mid = MiddleOfLargestEntry(ckpt);
  ASSERT_GT(mid, 0u);
  for (size_t i = mid; i < mid + 8; ++i) bytes[i] = static_cast<char>(bytes[i] ^ 0x5a);
  { std::ofstream(ckpt, std::ios::binary | std::ios::trunc) << bytes; }
  auto bad = net::LoadCheckpoint(ckpt);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("fails its CRC check"), std::string::npos) << bad.status().message();
  c.steps = 4;
  auto resumed = RunTraining(c, true, 0, false);
  ASSERT_FALSE(resumed.ok());
  EXPECT_NE(resumed.status().message().find("corrupt"), std::string::npos) << resumed.status().message();
  EXPECT_EQ(Slurp(ckpt), bytes);  // not overwritten
  // A cut copy (its zip directory is gone) and the same bytes handed over in memory.
  const std::string cut = bytes.substr(0, bytes.size() / 2);
  { std::ofstream(t.dir / "cut.ckpt", std::ios::binary | std::ios::trunc) << cut; }
  auto cut_file = net::LoadCheckpoint(t.dir / "cut.ckpt");
  ASSERT_FALSE(cut_file.ok());
  EXPECT_NE(cut_file.status().message().find("cut.ckpt: not a movedepth checkpoint"), std::string::npos)
      << cut_file.status().message();
  auto cut_bytes = net::LoadCheckpointBytes(cut, "in memory");
  ASSERT_FALSE(cut_bytes.ok());
  EXPECT_NE(cut_bytes.status().message().find("in memory: not a movedepth checkpoint"), std::string::npos)
      << cut_bytes.status().message();
  EXPECT_FALSE(net::LoadCheckpointBytes(bytes, "flipped").ok());
  // Found by tests/fuzz (checkpoint): an intact zip whose pickle names a type the archive does
  // not define; LibTorch threw torch::jit::ErrorReport (not a c10::Error) and it escaped.
  const std::string found = std::string(MOVEDEPTH_SOURCE_DIR) + "/tests/fuzz/regressions/checkpoint/unknown_type.ckpt";
  auto unknown = [&] {
    const testing::IgnoreLeaksHere torch_reader_leak;
    return net::LoadCheckpoint(found);
  }();
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("unknown_type.ckpt: not a movedepth checkpoint"), std::string::npos)
      << unknown.status().message();
  // NaN weights in an otherwise intact archive.
  net::MoveDepthModel m(LoadModelProfile(t.dir / "tiny.yaml").value());
  {
    torch::NoGradGuard ng;
    m->parameters()[3].fill_(std::nanf(""));
  }
  ASSERT_TRUE(net::SaveCheckpoint(t.dir / "nan.ckpt", *m, false).ok());
  auto nan = net::LoadCheckpoint(t.dir / "nan.ckpt");
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().message().find("non-finite"), std::string::npos) << nan.status().message();
  EXPECT_NE(nan.status().message().find(m->named_parameters().keys()[3]), std::string::npos) << nan.status().message();
}

// max_frame_gap > 1: each sample's cost-volume source is frame t-g with g in 1..max_frame_gap
// (never before the first frame), its metres the sum of the g steps; the triplet stays t-1, t, t+1;
// and a training run with the gaps and velocity supervision takes finite steps.
// n frames, frame i plain grey 20 i (frame_of reads the index back from a batch image), 1 + 0.1 i
// metres from frame i-1 to i; every frame with two neighbours a sample, all in one batch, no
// augmentation.
struct GreySequence {
  net::training::Sequence q;
  std::vector<net::training::SampleRef> samples;
  TrainConfig c;
  explicit GreySequence(int n) {
    q.k = Intrinsics{20, 20, 15.5, 7.5, 32, 16};
    for (int i = 0; i < n; ++i) {
      q.rgb.emplace_back(16, 32, CV_8UC3, cv::Scalar::all(20 * i));
      q.step_m.push_back(i == 0 ? std::nan("") : 1.0 + 0.1 * i);
    }
    for (int i = 1; i + 1 < n; ++i) samples.push_back({0, i});
    c.batch_size = static_cast<int>(samples.size());
    c.flip_prob = 0;
    c.color_jitter_prob = 0;
  }
  static int frame_of(const torch::Tensor& img) {
    return static_cast<int>(std::lround(img.mean().item<double>() * 255 / 20));
  }
};

TEST(Train, CostVolumeSourceAtVariedGaps) {
  GreySequence g(10);
  const net::training::Sequence& q = g.q;
  const std::vector<net::training::SampleRef>& samples = g.samples;
  TrainConfig& c = g.c;
  auto frame_of = GreySequence::frame_of;
  const net::training::Batch plain =
      net::training::MakeBatch({q}, samples, c, 0, torch::kCPU, IntrinsicsRule::kPixelCentre);
  EXPECT_FALSE(plain.source_aug.defined());  // gap 1: the spec's source, frame t-1
  c.max_frame_gap = 4;
  std::set<int> gaps;
  for (int step = 0; step < 6; ++step) {
    const net::training::Batch b = net::training::MakeBatch({q}, samples, c, step, torch::kCPU, IntrinsicsRule::kPixelCentre);
    ASSERT_TRUE(b.source_aug.defined());
    for (int64_t k = 0; k < b.raw[1].size(0); ++k) {
      const int t = frame_of(b.raw[1][k]);
      EXPECT_EQ(frame_of(b.raw[0][k]), t - 1);
      EXPECT_EQ(frame_of(b.raw[2][k]), t + 1);
      const int src = frame_of(b.source_aug[k]);
      const int g = t - src;
      ASSERT_GE(g, 1);
      ASSERT_LE(g, std::min(4, t));
      gaps.insert(g);
      double metres = 0;
      for (int i = src + 1; i <= t; ++i) metres += q.step_m[i];
      EXPECT_NEAR(b.source_m[k].item<double>(), metres, 1e-5);
      EXPECT_NEAR(b.step_m[k][0].item<double>(), q.step_m[t], 1e-5);
    }
  }
  EXPECT_EQ(gaps, (std::set<int>{1, 2, 3, 4}));

  Tiny tiny;
  tiny.config.max_frame_gap = 3;
  tiny.config.velocity_weight = 0.05;
  tiny.config.out_dir = tiny.dir / "gaps";
  auto r = RunTraining(tiny.config, false, 0, false);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->steps_done, 4);
  EXPECT_TRUE(std::isfinite(r->last_loss));
}

// The tiny sequences decoded into the trainer's cache (with their ground-truth poses and dense
// depth if asked), every frame with two neighbours a sample.
struct TinyCache {
  Tiny tiny;
  ModelProfile p = LoadModelProfile(tiny.config.profile).value();
  std::vector<net::training::Sequence> seqs;
  std::vector<net::training::SampleRef> samples;
  void Decode(bool ground_truth_poses, bool dense_depth = false) {
    for (const std::string& d : tiny.config.sequences) {
      FrameSourceOptions so;
      so.path = d;
      auto src = OpenFrameSource(so);
      ASSERT_TRUE(src.ok()) << src.status().message();
      seqs.push_back(net::training::DecodeSequence(**src, 0, (*src)->NumFrames(), p, {}, ground_truth_poses).value());
      if (dense_depth) {
        ASSERT_TRUE(net::training::AddDenseDepth(seqs.back(), **src).ok());
      }
      for (int i = 1; i + 1 < static_cast<int>(seqs.back().rgb.size()); ++i) {
        samples.push_back({static_cast<int>(seqs.size()) - 1, i});
      }
    }
  }
};

// `steps` optimiser steps on one term of the loss of batch b; its last value.
template <typename Term>
double Optimise(net::MoveDepthModelImpl& model, const net::training::Batch& b, const TrainConfig& c,
                torch::optim::Optimizer& opt, int steps, Term term) {
  double last = 0;
  for (int i = 0; i < steps; ++i) {
    const net::training::Losses L = net::training::TrainingLosses(model, b, c, 0);
    opt.zero_grad();
    term(L).backward();
    opt.step();
    last = term(L).template item<double>();
  }
  return last;
}

// Batches of 3 flipped half the time, no colour jitter, no auto-mask: what the supervision tests
// take batches with.
TrainConfig FlippingBatchConfig() {
  TrainConfig c;
  c.batch_size = 3;
  c.flip_prob = 0.5;
  c.color_jitter_prob = 0;
  c.mask_loss = false;
  return c;
}

// Whether batch sample k is some cached sample of t, as it is or mirrored, for which
// check(sample, mirrored) holds.
template <typename Check>
bool SomeSampleMatches(const TinyCache& t, const net::training::Batch& b, int64_t k, Check check) {
  const torch::Tensor img = (b.raw[1][k] * 255).round();
  for (const net::training::SampleRef& s : t.samples) {
    const cv::Mat& rgb = t.seqs[s.seq].rgb[s.index];
    const torch::Tensor rgb_t =
        torch::from_blob(rgb.data, {rgb.rows, rgb.cols, 3}, torch::kUInt8).permute({2, 0, 1}).to(torch::kFloat);
    const bool plain = torch::equal(img, rgb_t), mirrored = !plain && torch::equal(img, rgb_t.flip(2));
    if ((plain || mirrored) && check(s, mirrored)) return true;
  }
  return false;
}

// wide_sources: each sample also brings frames t-2 and t+2 (t-1 / t+1 where the sequence has none,
// flagged), their poses are composed from one-step poses in the right order, and they take part in
// the monocular loss only where they exist.
TEST(Train, WideSourcesJoinTheMonocularLoss) {
  namespace tr = net::training;
  const int n = 8;
  GreySequence g(n);
  const tr::Sequence& q = g.q;
  const std::vector<tr::SampleRef>& samples = g.samples;
  TrainConfig& c = g.c;
  auto frame_of = GreySequence::frame_of;
  EXPECT_FALSE(tr::MakeBatch({q}, samples, c, 0, torch::kCPU, IntrinsicsRule::kPixelCentre).wide_valid.defined());
  c.wide_sources = true;
  const tr::Batch b = tr::MakeBatch({q}, samples, c, 0, torch::kCPU, IntrinsicsRule::kPixelCentre);
  ASSERT_TRUE(b.wide_valid.defined());
  for (int64_t k = 0; k < b.raw[1].size(0); ++k) {
    const int t = frame_of(b.raw[1][k]);
    const bool before = t >= 2, after = t + 2 < n;
    EXPECT_EQ(frame_of(b.raw_wide[0][k]), before ? t - 2 : t - 1) << t;
    EXPECT_EQ(frame_of(b.raw_wide[1][k]), after ? t + 2 : t + 1) << t;
    EXPECT_EQ(b.wide_valid[k][0].item<float>(), before ? 1.0f : 0.0f) << t;
    EXPECT_EQ(b.wide_valid[k][1].item<float>(), after ? 1.0f : 0.0f) << t;
  }

  // The composition: T_{0->-2} from T_{-1->-2} and T_{0->-1}, with rotations that do not commute.
  const Pose3 world_from[3] = {
      Eigen::Translation3d(0.1, 0.0, 2.0) * Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.3, 1, 0.1).normalized()),
      Eigen::Translation3d(0.3, -0.1, 1.0) * Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 0.2, -0.5).normalized()),
      Eigen::Translation3d(0.0, 0.2, 0.0) * Eigen::AngleAxisd(0.1, Eigen::Vector3d(-0.4, 0.1, 1).normalized())};
  auto b_from_a = [&](int a, int bb) {  // world_from[0] is frame 0, [1] frame -1, [2] frame -2
    const Eigen::Matrix4d m = (world_from[bb].inverse() * world_from[a]).matrix();
    torch::Tensor t = torch::empty({1, 4, 4}, torch::kDouble);
    for (int r = 0; r < 4; ++r)
      for (int cc = 0; cc < 4; ++cc) t[0][r][cc] = m(r, cc);
    return t;
  };
  const torch::Tensor composed = tr::ComposeSteps(b_from_a(1, 2), b_from_a(0, 1));
  EXPECT_LT((composed - b_from_a(0, 2)).abs().max().item<double>(), 1e-12);
  EXPECT_GT((tr::ComposeSteps(b_from_a(0, 1), b_from_a(1, 2)) - b_from_a(0, 2)).abs().max().item<double>(), 1e-3);

  // The loss: equal to the plain one where no sample has t-2 or t+2, different where they do.
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(false));
  torch::manual_seed(3);
  net::MoveDepthModel model(t.p);
  model->eval();
  TrainConfig lc = FlippingBatchConfig();
  lc.flip_prob = 0;
  lc.mono_loss_scales = 1;
  std::vector<tr::SampleRef> edge, inner;
  for (const tr::SampleRef& s : t.samples) {
    const int frames = static_cast<int>(t.seqs[s.seq].rgb.size());
    (s.index - 2 < 0 && s.index + 2 >= frames ? edge : inner).push_back(s);
  }
  ASSERT_FALSE(inner.empty());
  auto mono_loss = [&](const std::vector<tr::SampleRef>& ss, bool wide) {
    TrainConfig cc = lc;
    cc.wide_sources = wide;
    cc.batch_size = static_cast<int>(std::min<size_t>(ss.size(), 3));
    torch::NoGradGuard ng;
    return tr::TrainingLosses(*model, tr::MakeBatch(t.seqs, ss, cc, 0, torch::kCPU, ProfileIntrinsicsRule(t.p)), cc, 0)
        .mono.item<double>();
  };
  EXPECT_GT(std::abs(mono_loss(inner, true) - mono_loss(inner, false)), 1e-6);
  // A 3-frame sequence: its one sample has neither t-2 nor t+2.
  std::vector<tr::Sequence> three = {t.seqs[0]};
  three[0].rgb.resize(3);
  three[0].timestamp_s.resize(3);
  three[0].speed_mps.resize(3);
  three[0].step_m.resize(3);
  const std::vector<tr::SampleRef> only = {{0, 1}};
  auto three_loss = [&](bool wide) {
    TrainConfig cc = lc;
    cc.wide_sources = wide;
    cc.batch_size = 1;
    torch::NoGradGuard ng;
    const tr::Batch bb = tr::MakeBatch(three, only, cc, 0, torch::kCPU, ProfileIntrinsicsRule(t.p));
    if (wide) {
      EXPECT_EQ(bb.wide_valid.sum().item<float>(), 0.0f);
    }
    return tr::TrainingLosses(*model, bb, cc, 0).mono.item<double>();
  };
  EXPECT_NEAR(three_loss(true), three_loss(false), 1e-7);

  // wide_sources_below_px: a bound no pixel's parallax is under leaves the plain loss; one every
  // pixel's is under leaves the ungated wide loss; one in between gives neither.
  auto gated_loss = [&](double below_px) {
    TrainConfig cc = lc;
    cc.wide_sources = true;
    cc.wide_sources_below_px = below_px;
    cc.batch_size = static_cast<int>(std::min<size_t>(inner.size(), 3));
    torch::NoGradGuard ng;
    return tr::TrainingLosses(*model, tr::MakeBatch(t.seqs, inner, cc, 0, torch::kCPU, ProfileIntrinsicsRule(t.p)), cc, 0)
        .mono.item<double>();
  };
  const double plain = mono_loss(inner, false), wide = mono_loss(inner, true);
  EXPECT_NEAR(gated_loss(1e-9), plain, 1e-7);
  EXPECT_NEAR(gated_loss(1000), wide, 1e-7);
  int neither = 0;  // the untrained model's parallax is small: some bound must fall inside its range
  for (double px : {1e-3, 1e-2, 0.03, 0.1, 0.3, 1.0, 3.0}) {
    const double between = gated_loss(px);
    neither += std::abs(between - plain) > 1e-7 && std::abs(between - wide) > 1e-7;
  }
  EXPECT_GT(neither, 0);
}

// pose_consistency_weight: the term is PoseNet's |output| for the pair (0, 0) plus |(0, -1) +
// (-1, 0)|, in degrees and metres; it adds weight x term to the loss, and optimising it alone
// drives it down (zero motion everywhere also does: README session 11).
TEST(Train, PoseConsistencyTerm) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(false));
  const ModelProfile& p = t.p;
  torch::manual_seed(3);
  net::MoveDepthModel model(p);
  model->train();
  TrainConfig c;
  c.batch_size = 2;
  c.flip_prob = 0;
  c.color_jitter_prob = 0;
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, 0, torch::kCPU, ProfileIntrinsicsRule(p));
  const tr::Losses off = tr::TrainingLosses(*model, b, c, 0);
  EXPECT_EQ(off.pose_consistency.item<double>(), 0.0);
  c.pose_consistency_weight = 2.0;
  const tr::Losses on = tr::TrainingLosses(*model, b, c, 0);
  const double term = on.pose_consistency.item<double>();
  EXPECT_GT(term, 0.0);  // a random PoseNet is not consistent
  // Batch norm in training mode makes each forward depend only on its own batch: the rest of
  // the loss is unchanged, so the totals differ by exactly weight x term.
  EXPECT_NEAR(on.total.item<double>() - off.total.item<double>(), 2.0 * term, 1e-4 * (1 + term));
  // The term by hand: PoseNet's raw outputs for (0, 0), (0, -1) and (-1, 0), in degrees and metres.
  {
    torch::NoGradGuard ng;
    torch::Tensor still, rev, fwd;
    model->PoseForward(b.aug[1], b.aug[1], false, &still);
    model->PoseForward(b.aug[1], b.aug[0], false, &rev);
    model->PoseForward(b.aug[0], b.aug[1], true, &fwd);
    const double deg = 180.0 / M_PI, r = p.velocity_ratio;
    double expect = 0;
    for (int64_t k = 0; k < still.size(0); ++k) {
      for (int j = 0; j < 6; ++j) {
        const double u = j < 3 ? deg : r;
        expect += u * (std::abs(still[k][j].item<double>()) + std::abs(rev[k][j].item<double>() + fwd[k][j].item<double>()));
      }
    }
    EXPECT_NEAR(term, expect / still.size(0), 1e-4 * (1 + term));
  }
  // Optimising the term alone (pose network only) lowers it.
  std::vector<torch::Tensor> pose_params;
  for (const auto& kv : model->named_parameters()) {
    if (kv.key().rfind("pose", 0) == 0) pose_params.push_back(kv.value());
  }
  ASSERT_FALSE(pose_params.empty());
  torch::optim::Adam opt(pose_params, torch::optim::AdamOptions(1e-3));
  const double last = Optimise(*model, b, c, opt, 30, [](const net::training::Losses& L) { return L.pose_consistency; });
  EXPECT_LT(last, 0.5 * term) << "from " << term;
}

// PoseTarget is PoseNet's raw 6-vector of cam_b_from_cam_a: turned back into a transform by the
// network's own parametrisation it gives the relative pose; flipped, its mirror image.
TEST(Train, PoseTargetIsTheRelativePose) {
  namespace tr = net::training;
  const Pose3 world_from_a = Eigen::Translation3d(1.0, -2.0, 3.0) * Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 0.5).normalized());
  const Pose3 world_from_b = Eigen::Translation3d(1.4, -1.9, 4.2) * Eigen::AngleAxisd(0.25, Eigen::Vector3d(0.2, 1, -0.3).normalized());
  const Eigen::Matrix4d b_from_a = (world_from_b.inverse() * world_from_a).matrix();
  Eigen::Matrix4d s = Eigen::Matrix4d::Identity();
  s(0, 0) = -1;
  for (bool flip : {false, true}) {
    const std::array<double, 6> v = tr::PoseTarget(world_from_a, world_from_b, flip);
    const torch::Tensor aa = torch::tensor({v[0], v[1], v[2]}, torch::kDouble).unsqueeze(0);
    const torch::Tensor t = torch::tensor({v[3], v[4], v[5]}, torch::kDouble).unsqueeze(0);
    const torch::Tensor m = net::TransformationFromParameters(aa, t, false)[0];
    const Eigen::Matrix4d want = flip ? Eigen::Matrix4d(s * b_from_a * s) : b_from_a;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) EXPECT_NEAR(m[r][c].item<double>(), want(r, c), 1e-6) << flip << " " << r << c;
  }
  for (double x : tr::PoseTarget(world_from_a, world_from_a, true)) EXPECT_NEAR(x, 0.0, 1e-12);
}

// pose_supervision_weight: each sample brings a pair of frames at a drawn gap (0 = the frame with
// itself, whose target is no motion) with the ground-truth target; the term is PoseNet's L1
// error in degrees and metres; pose_only trains on it alone, and doing so lowers it.
TEST(Train, PoseSupervisionTerm) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(true));
  const ModelProfile& p = t.p;
  for (const tr::Sequence& q : t.seqs) ASSERT_EQ(q.world_from_cam.size(), q.rgb.size());
  torch::manual_seed(5);
  net::MoveDepthModel model(p);
  model->train();
  TrainConfig c;
  c.batch_size = 4;
  c.flip_prob = 0.5;
  c.color_jitter_prob = 0;
  c.pose_supervision_weight = 1.0;
  c.pose_supervision_max_gap = 3;
  int still = 0, moving = 0;
  for (int step = 0; step < 8; ++step) {
    const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, step, torch::kCPU, ProfileIntrinsicsRule(p));
    ASSERT_TRUE(b.pose_target.defined());
    ASSERT_EQ(b.pose_target.size(0), 4);
    for (int64_t k = 0; k < 4; ++k) {
      const double target = b.pose_target[k].abs().sum().item<double>();
      ASSERT_TRUE(std::isfinite(target));
      if (torch::equal(b.pose_a[k], b.pose_b[k])) {
        ++still;
        EXPECT_EQ(target, 0.0);
      } else {
        ++moving;
        EXPECT_GT(target, 0.05);  // the tiny drives move ~0.5 m a frame
      }
    }
  }
  EXPECT_GT(still, 0);
  EXPECT_GT(moving, still);
  {  // Forward pairs only (the adaptation's setting): never a frame with itself, and always the
     // earlier frame first: the tiny drives drive forward, so cam_b_from_cam_a moves by -z.
    TrainConfig fwd = c;
    fwd.flip_prob = 0;
    fwd.pose_supervision_min_gap = 1;
    fwd.pose_supervision_reversed = false;
    for (int step = 0; step < 8; ++step) {
      const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, fwd, step, torch::kCPU, ProfileIntrinsicsRule(p));
      for (int64_t k = 0; k < 4; ++k) {
        EXPECT_FALSE(torch::equal(b.pose_a[k], b.pose_b[k]));
        EXPECT_LT(b.pose_target[k][5].item<double>(), -0.05) << "step " << step << " sample " << k;
      }
    }
  }
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, 0, torch::kCPU, ProfileIntrinsicsRule(p));
  c.pose_only = true;
  const tr::Losses first = tr::TrainingLosses(*model, b, c, 0);
  EXPECT_EQ(first.mono.item<double>(), 0.0);
  const double term = first.pose_supervision.item<double>();
  EXPECT_NEAR(first.total.item<double>(), term, 1e-6 * (1 + term));
  EXPECT_NEAR(term, first.pose_rotation_error_deg.item<double>() + first.pose_translation_error_m.item<double>(), 1e-5);
  {  // the two parts' weights
    TrainConfig w = c;
    w.pose_supervision_rotation_weight = 3.0;
    w.pose_supervision_translation_weight = 0.25;
    const tr::Losses L = tr::TrainingLosses(*model, b, w, 0);
    EXPECT_NEAR(L.pose_supervision.item<double>(),
                3.0 * first.pose_rotation_error_deg.item<double>() + 0.25 * first.pose_translation_error_m.item<double>(),
                1e-5 * (1 + term));
  }
  {  // by hand: PoseNet's raw output against the target, degrees and metres
    torch::NoGradGuard ng;
    torch::Tensor pose6;
    model->PoseForward(b.pose_a, b.pose_b, false, &pose6);
    double expect = 0;
    for (int64_t k = 0; k < 4; ++k) {
      for (int j = 0; j < 6; ++j) {
        const double u = j < 3 ? 180.0 / M_PI : p.velocity_ratio;
        expect += std::abs(u * pose6[k][j].item<double>() - (j < 3 ? 180.0 / M_PI : 1.0) * b.pose_target[k][j].item<double>());
      }
    }
    EXPECT_NEAR(term, expect / 4, 1e-4 * (1 + term));
  }
  // The full loss adds weight x term to what it is without the supervision.
  c.pose_only = false;
  c.mask_loss = false;
  const tr::Losses with = tr::TrainingLosses(*model, b, c, 0);
  TrainConfig off = c;
  off.pose_supervision_weight = 0;
  const tr::Losses without = tr::TrainingLosses(*model, b, off, 0);
  EXPECT_EQ(without.pose_supervision.item<double>(), 0.0);
  EXPECT_NEAR(with.total.item<double>() - without.total.item<double>(), term, 1e-4 * (1 + term));
  // pose_only, 40 Adam steps on this batch, lower the term by more than half.
  c.pose_only = true;
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-3));
  const double last = Optimise(*model, b, c, opt, 40, [](const net::training::Losses& L) { return L.pose_supervision; });
  EXPECT_LT(last, 0.5 * term) << "from " << term;
}

// Whether any parameter of m has a non-zero gradient.
bool HasGradient(torch::nn::Module& m) {
  for (const torch::Tensor& w : m.parameters()) {
    if (w.grad().defined() && w.grad().abs().sum().item<double>() > 0) return true;
  }
  return false;
}

// Gradients reach the model's modules named in `trained` and none of those in `frozen`.
void ExpectGradients(net::MoveDepthModelImpl& model, const std::vector<std::string>& trained,
                     const std::vector<std::string>& frozen) {
  const auto modules = model.named_children();
  for (const std::string& name : trained) EXPECT_TRUE(HasGradient(*modules[name])) << name;
  for (const std::string& name : frozen) EXPECT_FALSE(HasGradient(*modules[name])) << name;
}

// pose_photometric_only: the same L_mono as the full loss (the frozen DepthNet's depth, PoseNet's
// poses), no multi-view terms and the branch not run, gradients reach PoseNet alone, and
// optimising the loss through PoseNet lowers it.
TEST(Train, PosePhotometricOnlyTrainsPoseNetAlone) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(false, false));
  torch::manual_seed(8);
  net::MoveDepthModel model(t.p);
  model->train();
  TrainConfig full = FlippingBatchConfig();
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, full, 1, torch::kCPU, ProfileIntrinsicsRule(t.p));
  const double mono_full = tr::TrainingLosses(*model, b, full, 0).mono.item<double>();
  TrainConfig c = full;
  c.pose_photometric_only = true;
  model->zero_grad();
  const tr::Losses L = tr::TrainingLosses(*model, b, c, 0);
  EXPECT_GT(L.mono.item<double>(), 0.0);
  EXPECT_NEAR(L.mono.item<double>(), mono_full, 1e-5 * (1 + mono_full));
  EXPECT_EQ(L.mvs.item<double>(), 0.0);
  EXPECT_EQ(L.fuse.item<double>(), 0.0);
  EXPECT_FALSE(L.forward.mvs.depth.defined());
  EXPECT_FALSE(L.forward.hypotheses.defined());
  EXPECT_NEAR(L.total.item<double>(), L.mono.item<double>(), 1e-7);
  L.total.backward();
  ExpectGradients(*model, {"pose_encoder", "pose"}, {"mono_encoder", "mono_depth", "mvs_encoder", "reg3d", "mask_cnn"});
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-3));
  const double first = L.mono.item<double>();
  const double last = Optimise(*model, b, c, opt, 30, [](const tr::Losses& l) { return l.mono; });
  EXPECT_LT(last, first);
}

// A pose_photometric_only run from a checkpoint changes PoseNet's parameters and batch-norm
// statistics and leaves every other module's exactly as they were.
TEST(Train, PosePhotometricOnlyRunKeepsTheOtherModules) {
  Tiny t;
  TrainConfig a = t.config;
  a.out_dir = t.dir / "a";
  ASSERT_TRUE(RunTraining(a, false, 0, false).ok());
  TrainConfig c = t.config;
  c.init_weights = a.out_dir + "/model.ckpt";
  c.out_dir = t.dir / "pose";
  c.pose_photometric_only = true;
  c.velocity_weight = 0.1;
  c.learning_rate = 1e-3;
  auto run = RunTraining(c, false, 0, false);
  ASSERT_TRUE(run.ok()) << run.status().message();
  auto before = net::LoadCheckpoint(a.out_dir + "/model.ckpt");
  auto after = net::LoadCheckpoint(c.out_dir + "/model.ckpt");
  ASSERT_TRUE(before.ok() && after.ok());
  auto changed = [&](bool buffers, const std::string& module) {
    const auto pb = buffers ? (*before)->named_buffers() : (*before)->named_parameters();
    const auto pa = buffers ? (*after)->named_buffers() : (*after)->named_parameters();
    bool any = false;
    int seen = 0;
    for (const auto& kv : pb) {
      if (kv.key().rfind(module + ".", 0) != 0 || !kv.value().is_floating_point()) continue;
      ++seen;
      any = any || !torch::equal(kv.value(), pa[kv.key()]);
    }
    EXPECT_GT(seen, 0) << module;
    return any;
  };
  for (const char* m : {"pose_encoder", "pose"}) EXPECT_TRUE(changed(false, m)) << m;
  EXPECT_TRUE(changed(true, "pose_encoder")) << "PoseNet's batch norm statistics";
  for (const char* m : {"mono_encoder", "mono_depth", "mvs_encoder", "reg3d", "up", "mask_cnn"}) {
    EXPECT_FALSE(changed(false, m)) << m;
  }
  for (const char* m : {"mono_encoder", "mvs_encoder", "reg3d"}) {  // the modules with batch norm
    EXPECT_FALSE(changed(true, m)) << m << " batch norm statistics";
  }
}

// mvs_depth_supervision_weight: frame 0's dense depth comes with the batch (flipped with it), the
// term is the per-sample mean |e - mean e| of e = log D_mvs - log D_gt over pixels with depth
// (so it does not change when the ground truth is scaled), the loss adds weight x (term + the same
// on the fused depth), and
// mvs_only leaves DepthNet and PoseNet without gradients while the MVS branch gets them.
TEST(Train, MvsDepthSupervisionTerm) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(false, true));
  for (const tr::Sequence& q : t.seqs) {
    ASSERT_EQ(q.depth_gt.size(), q.rgb.size());
    EXPECT_GT(cv::countNonZero(q.depth_gt[1]), t.p.width * t.p.height / 4);
  }
  const ModelProfile& p = t.p;
  torch::manual_seed(6);
  net::MoveDepthModel model(p);
  model->train();
  TrainConfig c = FlippingBatchConfig();
  c.mvs_depth_supervision_weight = 2.0;
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, 1, torch::kCPU, ProfileIntrinsicsRule(p));
  ASSERT_TRUE(b.depth_gt.defined());
  ASSERT_EQ(b.depth_gt.sizes(), (std::vector<int64_t>{3, 1, p.height, p.width}));
  // Each sample's depth is its cached frame's, mirrored where the image was.
  for (int64_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(SomeSampleMatches(t, b, k, [&](const tr::SampleRef& s, bool mirrored) {
      const cv::Mat& d = t.seqs[s.seq].depth_gt[s.index];
      const torch::Tensor cached = torch::from_blob(d.data, {1, d.rows, d.cols}, torch::kFloat);
      return torch::equal(b.depth_gt[k], mirrored ? cached.flip(2) : cached);
    })) << "sample " << k;
  }
  const tr::Losses L = tr::TrainingLosses(*model, b, c, 0);
  const double term = L.mvs_depth_supervision.item<double>();
  {  // by hand, in double
    const torch::Tensor d = L.forward.mvs.depth.detach().to(torch::kDouble);
    const torch::Tensor g = b.depth_gt.squeeze(1).to(torch::kDouble);
    double expect = 0;
    for (int64_t k = 0; k < 3; ++k) {
      const torch::Tensor dt = d[k].contiguous(), gt = g[k].contiguous();
      auto dk = dt.accessor<double, 2>();
      auto gk = gt.accessor<double, 2>();
      std::vector<double> e;
      for (int64_t y = 0; y < p.height; ++y) {
        for (int64_t x = 0; x < p.width; ++x) {
          if (gk[y][x] > 0) e.push_back(std::log(dk[y][x]) - std::log(gk[y][x]));
        }
      }
      const double mean = std::accumulate(e.begin(), e.end(), 0.0) / e.size();
      double sum = 0;
      for (double v : e) sum += std::abs(v - mean);
      expect += sum / e.size() / 3;
    }
    EXPECT_NEAR(term, expect, 1e-4 * (1 + expect));
  }
  EXPECT_GT(term, 0.0);
  tr::Batch scaled = b;
  scaled.depth_gt = b.depth_gt * 7.5;
  EXPECT_NEAR(tr::TrainingLosses(*model, scaled, c, 0).mvs_depth_supervision.item<double>(), term, 1e-4 * (1 + term));
  TrainConfig off = c;
  off.mvs_depth_supervision_weight = 0;
  const tr::Losses without = tr::TrainingLosses(*model, b, off, 0);
  EXPECT_EQ(without.mvs_depth_supervision.item<double>(), 0.0);
  const double fused = L.fuse_depth_supervision.item<double>();
  EXPECT_GT(fused, 0.0);
  EXPECT_NEAR(L.total.item<double>() - without.total.item<double>(), 2.0 * (term + fused), 1e-4 * (1 + term));
  // mvs_only: no L_mono, and gradients reach the MVS branch only.
  c.mvs_only = true;
  model->zero_grad();
  const tr::Losses mvs = tr::TrainingLosses(*model, b, c, 0);
  EXPECT_EQ(mvs.mono.item<double>(), 0.0);
  mvs.total.backward();
  ExpectGradients(*model, {"reg3d", "mvs_encoder", "mask_cnn"}, {"mono_encoder", "mono_depth", "pose_encoder", "pose"});
  // Optimising the term alone lowers it.
  // (The MVS depth stays inside the hypothesis range around the untrained prior, so only part of
  // the error can go.)
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(3e-3));
  const double last = Optimise(*model, b, c, opt, 40, [](const net::training::Losses& L) { return L.mvs_depth_supervision; });
  EXPECT_LT(last, 0.9 * term) << "from " << term;
}

// sparse_depth_weight (adaptation's triangulated tracks): SetSparseDepth keeps the points inside
// the image with depth and weight, in normalised coordinates, and refuses too few frames; frame 0's
// points come with the batch (x mirrored with a flipped sample, padded with weight 0); the term is
// the weighted per-sample mean |e - mean e| of e = log D - log z, D sampled bilinearly at each
// point, on the full-resolution mono depth, the MVS depth and the fused depth; it does not change
// when the points are scaled; the loss adds weight x the three; optimising it lowers the mono term.
TEST(Train, SparseDepthTerm) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(false, true));
  const ModelProfile& p = t.p;
  // Points from the dense truth on a sparse lattice, in the pixels of an input twice the network
  // size, 0.3 network pixels right of the pixel centres; weights 1..3; two that must be left out.
  const int in_w = 2 * p.width, in_h = 2 * p.height;
  size_t kept_in_frame1 = 0;
  for (tr::Sequence& q : t.seqs) {
    SparseDepthFrames frames(q.rgb.size());
    for (size_t i = 0; i < q.rgb.size(); ++i) {
      for (int y = 0; y < p.height; y += 3) {
        for (int x = (y / 3) % 5; x + 1 < p.width; x += 5) {
          const float z = q.depth_gt[i].at<float>(y, x);
          if (z <= 0) continue;
          // Network pixel (x, y)'s centre is input pixel (2x + 0.5, 2y + 0.5).
          frames[i].push_back({2.0f * x + 0.5f + 0.6f, 2.0f * y + 0.5f, z, 1.0f + x % 3});
        }
      }
      if (&q == &t.seqs[0] && i == 1) kept_in_frame1 = frames[i].size();
      frames[i].push_back({-5.0f, 3.0f, 10.0f, 1.0f});  // outside the image
      frames[i].push_back({5.0f, 3.0f, 10.0f, 0.0f});   // no weight
    }
    EXPECT_NE(tr::SetSparseDepth(q, SparseDepthFrames(2), in_w, in_h).message().find("sparse depth for 2 frames"),
              std::string::npos);
    ASSERT_TRUE(tr::SetSparseDepth(q, frames, in_w, in_h).ok());
    ASSERT_EQ(q.sparse_depth.size(), q.rgb.size());
    ASSERT_EQ(static_cast<size_t>(q.sparse_depth[1].rows) + 2, frames[1].size());
    const cv::Mat& r = q.sparse_depth[1];
    // Back in network pixels (grid_sample, align_corners = false): 0.3 right of a lattice centre.
    const float net_x = ((r.at<float>(0, 0) + 1) * p.width - 1) / 2, net_y = ((r.at<float>(0, 1) + 1) * p.height - 1) / 2;
    const float lattice_x = (frames[1][0].u - 0.5f - 0.6f) / 2, lattice_y = (frames[1][0].v - 0.5f) / 2;
    EXPECT_NEAR(net_x, lattice_x + 0.3f, 1e-4);
    EXPECT_NEAR(net_y, lattice_y, 1e-4);
    EXPECT_FLOAT_EQ(lattice_x, std::round(lattice_x));
    EXPECT_EQ(r.at<float>(0, 2), frames[1][0].depth_m);
    EXPECT_EQ(r.at<float>(0, 3), frames[1][0].weight);
  }
  ASSERT_GT(kept_in_frame1, 20u);
  torch::manual_seed(8);
  net::MoveDepthModel model(p);
  model->train();
  TrainConfig c = FlippingBatchConfig();
  c.sparse_depth_weight = 0.5;
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, 1, torch::kCPU, ProfileIntrinsicsRule(p));
  ASSERT_TRUE(b.sparse_depth.defined());
  ASSERT_EQ(b.sparse_depth.dim(), 3);
  ASSERT_EQ(b.sparse_depth.size(0), 3);
  ASSERT_EQ(b.sparse_depth.size(2), 4);
  for (int64_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(SomeSampleMatches(t, b, k, [&](const tr::SampleRef& s, bool mirrored) {
      const cv::Mat& d = t.seqs[s.seq].sparse_depth[s.index];
      torch::Tensor cached = torch::from_blob(d.data, {d.rows, 4}, torch::kFloat).clone();
      if (mirrored) cached.select(1, 0).neg_();
      return torch::equal(b.sparse_depth[k].narrow(0, 0, d.rows), cached) &&
             b.sparse_depth[k].narrow(0, d.rows, b.sparse_depth.size(1) - d.rows).abs().sum().item<double>() == 0;
    })) << "sample " << k;
  }
  {  // Every sample mirrored: the points' x is negated.
    TrainConfig all_flipped = c;
    all_flipped.flip_prob = 1.0;
    const tr::Batch m = tr::MakeBatch(t.seqs, t.samples, all_flipped, 1, torch::kCPU, ProfileIntrinsicsRule(p));
    for (int64_t k = 0; k < 3; ++k) {
      EXPECT_TRUE(SomeSampleMatches(t, m, k, [&](const tr::SampleRef& s, bool mirrored) {
        const cv::Mat& d = t.seqs[s.seq].sparse_depth[s.index];
        const torch::Tensor cached = torch::from_blob(d.data, {d.rows, 4}, torch::kFloat);
        return mirrored && torch::equal(m.sparse_depth[k].narrow(0, 0, d.rows).select(1, 0), -cached.select(1, 0)) &&
               torch::equal(m.sparse_depth[k].narrow(0, 0, d.rows).narrow(1, 1, 3), cached.narrow(1, 1, 3));
      })) << "mirrored sample " << k;
    }
  }
  const tr::Losses L = tr::TrainingLosses(*model, b, c, 0);
  auto by_hand = [&](const torch::Tensor& depth) {  // B x 1 x H x W; bilinear, border-clamped
    const torch::Tensor d = depth.detach().to(torch::kDouble).contiguous();
    const torch::Tensor pts = b.sparse_depth.to(torch::kDouble).contiguous();
    auto dk = d.accessor<double, 4>();
    auto pk = pts.accessor<double, 3>();
    const int64_t W = d.size(3), H = d.size(2);
    double expect = 0;
    for (int64_t k = 0; k < 3; ++k) {
      std::vector<double> e, w;
      for (int64_t i = 0; i < pts.size(1); ++i) {
        if (!(pk[k][i][2] > 0 && pk[k][i][3] > 0)) continue;
        const double px = std::clamp(((pk[k][i][0] + 1) * W - 1) / 2, 0.0, W - 1.0);
        const double py = std::clamp(((pk[k][i][1] + 1) * H - 1) / 2, 0.0, H - 1.0);
        const int64_t x0 = static_cast<int64_t>(std::floor(px)), y0 = static_cast<int64_t>(std::floor(py));
        const int64_t x1 = std::min(x0 + 1, W - 1), y1 = std::min(y0 + 1, H - 1);
        const double fx = px - x0, fy = py - y0;
        const double v = (1 - fy) * ((1 - fx) * dk[k][0][y0][x0] + fx * dk[k][0][y0][x1]) +
                         fy * ((1 - fx) * dk[k][0][y1][x0] + fx * dk[k][0][y1][x1]);
        e.push_back(std::log(v) - std::log(pk[k][i][2]));
        w.push_back(pk[k][i][3]);
      }
      double mean = 0, sw = 0, sum = 0;
      for (size_t i = 0; i < e.size(); ++i) mean += w[i] * e[i], sw += w[i];
      mean /= sw;
      for (size_t i = 0; i < e.size(); ++i) sum += w[i] * std::abs(e[i] - mean);
      expect += sum / sw / 3;
    }
    return expect;
  };
  const torch::Tensor mono_depth = net::DispToDepth(L.forward.disp[0], p.min_depth, p.max_depth);
  ASSERT_EQ(mono_depth.size(3), p.width) << "disp[0] is at full resolution";
  const double mono = L.sparse_mono.item<double>(), mvs = L.sparse_mvs.item<double>();
  const double fuse = L.sparse_fuse.item<double>();
  EXPECT_NEAR(mono, by_hand(mono_depth), 1e-4 * (1 + mono));
  EXPECT_NEAR(mvs, by_hand(L.forward.mvs.depth.unsqueeze(1)), 1e-4 * (1 + mvs));
  EXPECT_NEAR(fuse, by_hand(L.forward.depth_fuse), 1e-4 * (1 + fuse));
  EXPECT_GT(mono, 0.0);
  tr::Batch scaled = b;
  scaled.sparse_depth = b.sparse_depth.clone();
  scaled.sparse_depth.select(2, 2).mul_(7.5);
  EXPECT_NEAR(tr::TrainingLosses(*model, scaled, c, 0).sparse_mono.item<double>(), mono, 1e-4 * (1 + mono));
  TrainConfig off = c;
  off.sparse_depth_weight = 0;
  const tr::Losses without = tr::TrainingLosses(*model, b, off, 0);
  EXPECT_EQ(without.sparse_mono.item<double>(), 0.0);
  EXPECT_NEAR(L.total.item<double>() - without.total.item<double>(), 0.5 * (mono + mvs + fuse), 1e-4 * (1 + mono));
  torch::optim::Adam opt(model->parameters(), torch::optim::AdamOptions(1e-3));
  const double last = Optimise(*model, b, c, opt, 30, [](const net::training::Losses& L) { return L.sparse_mono; });
  EXPECT_LT(last, 0.7 * mono) << "from " << mono;
}

// The optical flow's points (multi_view_only) stay apart from the tracks: their term fits the MVS
// and fused depths and never reaches DepthNet or PoseNet.
TEST(Train, MultiViewPointsTrainOnlyTheMultiViewBranch) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(false, true));
  const ModelProfile& p = t.p;
  for (size_t s = 0; s < t.seqs.size(); ++s) {
    tr::Sequence& q = t.seqs[s];
    SparseDepthFrames frames(q.rgb.size());
    size_t marked = 0, tracks = 0;
    for (size_t i = 0; i < q.rgb.size(); ++i) {
      for (int y = 1; y < p.height; y += 3) {
        for (int x = 1; x < p.width; x += 4) {
          const float z = q.depth_gt[i].at<float>(y, x);
          if (z <= 0) continue;
          SparseDepthPoint pt{static_cast<float>(x), static_cast<float>(y), z, 1.0f};
          pt.multi_view_only = s == 0 && (x + y) % 2 == 0;  // the second sequence: tracks only
          (pt.multi_view_only ? marked : tracks) += 1;
          frames[i].push_back(pt);
        }
      }
    }
    ASSERT_TRUE(tr::SetSparseDepth(q, frames, p.width, p.height).ok());
    size_t got_tracks = 0, got_marked = 0;
    for (const cv::Mat& m : q.sparse_depth) got_tracks += m.rows;
    for (const cv::Mat& m : q.mvs_points) got_marked += m.rows;
    EXPECT_EQ(got_tracks, tracks) << "sequence " << s;
    EXPECT_EQ(got_marked, marked) << "sequence " << s;
    if (s == 0) {
      ASSERT_GT(marked, 100u);
      ASSERT_EQ(q.mvs_points.size(), q.rgb.size());
    } else {
      EXPECT_TRUE(q.mvs_points.empty()) << "no marked point: no list";
    }
  }
  torch::manual_seed(9);
  net::MoveDepthModel model(p);
  model->train();
  TrainConfig c = FlippingBatchConfig();
  c.mvs_points_weight = 0.5;
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, 1, torch::kCPU, ProfileIntrinsicsRule(p));
  ASSERT_TRUE(b.mvs_points.defined());
  EXPECT_FALSE(b.sparse_depth.defined()) << "sparse_depth_weight is 0";
  ASSERT_EQ(b.mvs_points.size(0), 3);
  EXPECT_FALSE(tr::PlainBatch(t.seqs, t.samples, torch::kCPU, ProfileIntrinsicsRule(p)).mvs_points.defined())
      << "the held-out checks never see them";
  const tr::Losses L = tr::TrainingLosses(*model, b, c, 0);
  const torch::Tensor has = (b.mvs_points.select(2, 3) > 0).sum(1) > 0;
  ASSERT_GT(has.sum().item<int64_t>(), 0);
  auto mean_fit = [&](const torch::Tensor& depth) {
    const torch::Tensor shape = tr::FitSparseDepth(depth.detach(), b.mvs_points).shape;
    return (shape * has.to(shape.scalar_type())).sum().item<double>() / has.sum().item<double>();
  };
  const double mvs = L.points_mvs.item<double>(), fuse = L.points_fuse.item<double>();
  EXPECT_GT(mvs, 0.0);
  EXPECT_NEAR(mvs, mean_fit(L.forward.mvs.depth.unsqueeze(1)), 1e-5 * (1 + mvs));
  EXPECT_NEAR(fuse, mean_fit(L.forward.depth_fuse), 1e-5 * (1 + fuse));
  EXPECT_EQ(L.sparse_mono.item<double>(), 0.0);
  TrainConfig off = c;
  off.mvs_points_weight = 0;
  const tr::Losses without = tr::TrainingLosses(*model, b, off, 0);
  EXPECT_EQ(without.points_mvs.item<double>(), 0.0);
  EXPECT_NEAR(L.total.item<double>() - without.total.item<double>(), 0.5 * (mvs + fuse), 1e-4 * (1 + mvs));
  // The term's gradient: the multi-view branch and U get it, DepthNet and PoseNet do not.
  model->zero_grad();
  (L.points_mvs + L.points_fuse).backward();
  auto grad_norm = [&](const std::string& prefix) {
    double sum = 0;
    for (const auto& kv : model->named_parameters(true)) {
      if (kv.key().rfind(prefix, 0) == 0 && kv.value().grad().defined()) sum += kv.value().grad().abs().sum().item<double>();
    }
    return sum;
  };
  EXPECT_GT(grad_norm("reg3d."), 0.0);
  EXPECT_GT(grad_norm("mask_cnn."), 0.0);
  EXPECT_EQ(grad_norm("mono_encoder."), 0.0);
  EXPECT_EQ(grad_norm("mono_depth."), 0.0);
  EXPECT_EQ(grad_norm("pose_encoder."), 0.0);
  EXPECT_EQ(grad_norm("pose."), 0.0);
}

// geometric_source_pose: the batch carries the trajectory's T_{0->source} (mirrored with the
// sample) and the one-step length; the cost volume then warps with its rotation and direction at
// PoseNet's one-step length x the trajectory's ratio of baselines, and PoseNet's pose where the
// trajectory has none.
TEST(Train, GeometricSourcePoseWarpsTheCostVolume) {
  namespace tr = net::training;
  TinyCache t;
  ASSERT_NO_FATAL_FAILURE(t.Decode(true));
  ASSERT_FALSE(t.seqs[0].world_from_cam.empty());
  TrainConfig c = FlippingBatchConfig();
  c.max_frame_gap = 3;
  c.geometric_source_pose = true;
  const tr::Batch b = tr::MakeBatch(t.seqs, t.samples, c, 2, torch::kCPU, ProfileIntrinsicsRule(t.p));
  ASSERT_TRUE(b.geo_source_from_cur_m.defined());
  ASSERT_EQ(b.geo_source_from_cur_m.size(0), 3);
  const Eigen::Matrix4d f = Eigen::Vector4d(-1, 1, 1, 1).asDiagonal();
  // Sample k of `batch` is a cached sample (mirrored if asked) whose T_{0->t-g} (g = 1..3,
  // mirrored as the images) and one-step length the batch holds.
  auto carries_the_trajectory = [&](const tr::Batch& batch, int64_t k, bool must_be_mirrored) {
    return SomeSampleMatches(t, batch, k, [&](const tr::SampleRef& s, bool mirrored) {
      if (must_be_mirrored && !mirrored) return false;
      const auto& w = t.seqs[s.seq].world_from_cam;
      const double step = (w[s.index - 1]->inverse() * *w[s.index]).translation().norm();
      if (std::abs(batch.geo_step_m[k].item<double>() - step) > 1e-4 * (1 + step)) return false;
      for (int g = 1; g <= std::min(3, s.index); ++g) {
        Eigen::Matrix4d m = (w[s.index - g]->inverse() * *w[s.index]).matrix();
        if (mirrored) m = f * m * f;
        double err = 0;
        for (int r = 0; r < 4; ++r) {
          for (int q = 0; q < 4; ++q) {
            err = std::max(err, std::abs(batch.geo_source_from_cur_m[k][r][q].item<double>() - m(r, q)));
          }
        }
        if (err < 1e-4) return true;
      }
      return false;
    });
  };
  TrainConfig flipped = c;
  flipped.flip_prob = 1.0;
  const tr::Batch all_mirrored = tr::MakeBatch(t.seqs, t.samples, flipped, 2, torch::kCPU, ProfileIntrinsicsRule(t.p));
  for (int64_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(carries_the_trajectory(b, k, false)) << "sample " << k;
    EXPECT_TRUE(carries_the_trajectory(all_mirrored, k, true)) << "mirrored sample " << k;
  }
  torch::manual_seed(3);
  net::MoveDepthModel model(t.p);
  model->eval();
  torch::NoGradGuard ng;
  torch::Tensor step = b.geo_step_m.clone();
  step[0] = std::numeric_limits<float>::quiet_NaN();  // no trajectory for sample 0
  const net::TrainingForwardOutputs geo =
      net::TrainingForward(*model, b.aug, b.Kq, b.invKq, false, {}, b.source_aug, false, b.geo_source_from_cur_m, step);
  const net::TrainingForwardOutputs own =
      net::TrainingForward(*model, b.aug, b.Kq, b.invKq, false, {}, b.source_aug, false);
  EXPECT_TRUE(torch::equal(own.t_cost_volume, own.t_source)) << "no trajectory: PoseNet's pose";
  EXPECT_TRUE(torch::allclose(geo.t_cost_volume[0], geo.t_source[0])) << "sample 0 has no step length";
  for (int64_t k = 1; k < 3; ++k) {
    const torch::Tensor m = b.geo_source_from_cur_m[k], w = geo.t_cost_volume[k];
    EXPECT_TRUE(torch::allclose(w.narrow(0, 0, 3).narrow(1, 0, 3), m.narrow(0, 0, 3).narrow(1, 0, 3), 1e-5, 1e-6))
        << "the trajectory's rotation, sample " << k;
    const torch::Tensor tw = w.narrow(0, 0, 3).select(1, 3), tm = m.narrow(0, 0, 3).select(1, 3);
    const double unit = geo.t_m1[k].narrow(0, 0, 3).select(1, 3).norm().item<double>();
    EXPECT_NEAR(tw.norm().item<double>(), unit * tm.norm().item<double>() / b.geo_step_m[k].item<double>(),
                1e-5 * (1 + unit))
        << "PoseNet's one-step length x the ratio of baselines, sample " << k;
    EXPECT_NEAR((tw / tw.norm()).dot(tm / tm.norm()).item<double>(), 1.0, 1e-6) << "the trajectory's direction";
  }
  EXPECT_FALSE(torch::allclose(geo.mvs.depth, own.mvs.depth)) << "the cost volume reads the pose";
}

TEST(Train, BadInputsAreClearErrors) {
  Tiny t;
  TrainConfig c = t.config;
  c.out_dir = t.dir / "bad";
  WriteText(c.out_dir + "/last.ckpt", "truncated");
  auto junk = RunTraining(c, true, 0, false);
  ASSERT_FALSE(junk.ok());
  EXPECT_NE(junk.status().message().find("last.ckpt: not a movedepth checkpoint"), std::string::npos)
      << junk.status().message();
  // A checkpoint of another profile.
  auto lite = DepthEstimator::Create(BuiltinModelProfile("lite").value(), 1);
  ASSERT_TRUE((*lite)->Save(c.out_dir + "/last.ckpt").ok());
  auto other = RunTraining(c, true, 0, false);
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.status().message().find("'lite' but 'tiny'"), std::string::npos) << other.status().message();
  // A split naming frames that do not exist.
  WriteText(t.dir / "split.txt", "seq101/synth_sync 40 l\n");
  c.sequences.clear();
  c.split_file = t.dir / "split.txt";
  c.split_root = t.dir.path();
  auto split = RunTraining(c, false, 0, false);
  ASSERT_FALSE(split.ok());
  EXPECT_NE(split.status().message().find("frame 40"), std::string::npos) << split.status().message();
  // An unknown profile name lists the built-in ones.
  TrainConfig hc = t.config;
  hc.profile = "huge";
  auto huge = RunTraining(hc, false, 0, false);
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.status().message().find("official, paper, lite"), std::string::npos) << huge.status().message();
  // Missing config key.
  WriteText(t.dir / "t.yaml", "steps: 10\n");
  auto cfg = LoadTrainConfig(t.dir / "t.yaml");
  ASSERT_FALSE(cfg.ok());
  EXPECT_NE(cfg.status().message().find("'sequences'"), std::string::npos);
  // Out-of-range keys are named; float64 does not resume.
  // Supervision a drive cannot give: a copy of the first drive without the folder it would come from.
  auto run_without = [&](const std::string& tag, const std::string& folder, void (*set)(TrainConfig&)) {
    const std::filesystem::path seq(t.config.sequences.front());
    const std::filesystem::path root = std::filesystem::path(t.dir / tag) / seq.parent_path().filename();
    std::filesystem::create_directories(root.parent_path());
    std::filesystem::copy(seq.parent_path(), root, std::filesystem::copy_options::recursive);
    std::filesystem::remove_all(root / seq.filename() / folder);
    TrainConfig rc = t.config;
    rc.sequences = {(root / seq.filename()).string()};
    rc.out_dir = t.dir / (tag + "_run");
    set(rc);
    return RunTraining(rc, false, 0, false);
  };
  // Pose supervision on sequences without ground-truth poses (a drive without OXTS).
  auto no_gt = run_without("nogt", "oxts", [](TrainConfig& rc) { rc.pose_supervision_weight = 1.0; });
  ASSERT_FALSE(no_gt.ok());
  EXPECT_NE(no_gt.status().message().find("pose_supervision_weight needs ground-truth poses"), std::string::npos)
      << no_gt.status().message();
  // Dense depth supervision on a drive without dense depth.
  auto no_depth = run_without("nodepth", "proj_depth", [](TrainConfig& rc) { rc.mvs_depth_supervision_weight = 1.0; });
  ASSERT_FALSE(no_depth.ok());
  EXPECT_NE(no_depth.status().message().find("mvs_depth_supervision_weight needs dense ground-truth depth"),
            std::string::npos)
      << no_depth.status().message();
  WriteText(t.dir / "pm.yaml", "sequences: [a]\npose_only: true\npose_supervision_weight: 1\nmvs_only: true\n");
  auto both = LoadTrainConfig(t.dir / "pm.yaml");
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.status().message().find("'mvs_only'"), std::string::npos) << both.status().message();
  WriteText(t.dir / "ppm.yaml", "sequences: [a]\npose_photometric_only: true\nmvs_only: true\n");
  auto photo_mvs = LoadTrainConfig(t.dir / "ppm.yaml");
  ASSERT_FALSE(photo_mvs.ok());
  EXPECT_NE(photo_mvs.status().message().find("'pose_photometric_only' excludes 'mvs_only'"), std::string::npos)
      << photo_mvs.status().message();
  WriteText(t.dir / "gaps.yaml", "sequences: [a]\npose_supervision_min_gap: 3\npose_supervision_max_gap: 2\n");
  auto gaps = LoadTrainConfig(t.dir / "gaps.yaml");
  ASSERT_FALSE(gaps.ok());
  EXPECT_NE(gaps.status().message().find("'pose_supervision_min_gap' (3)"), std::string::npos) << gaps.status().message();
  WriteText(t.dir / "p.yaml", "sequences: [a]\npose_only: true\n");
  auto pose_only = LoadTrainConfig(t.dir / "p.yaml");
  ASSERT_FALSE(pose_only.ok());
  EXPECT_NE(pose_only.status().message().find("'pose_supervision_weight'"), std::string::npos) << pose_only.status().message();
  for (const std::string key : {"precision: float16", "mono_loss_scales: 5"}) {
    WriteText(t.dir / "k.yaml", "sequences: [a]\n" + key + "\n");
    auto bad = LoadTrainConfig(t.dir / "k.yaml");
    ASSERT_FALSE(bad.ok()) << key;
    EXPECT_NE(bad.status().message().find(key.substr(0, key.find(':'))), std::string::npos) << bad.status().message();
  }
  TrainConfig fc = t.config;
  fc.precision = "float64";
  auto f64 = RunTraining(fc, true, 0, false);
  ASSERT_FALSE(f64.ok());
  EXPECT_NE(f64.status().message().find("--resume is not supported"), std::string::npos) << f64.status().message();
}

// Every committed training config and model profile (configs/, its experiments/ and ablation/) loads; a
// training config's profile, where it names a YAML file, loads too (paths are repository-relative).
TEST(Configs, CommittedTrainingConfigsAndProfilesLoad) {
  namespace fs = std::filesystem;
  const fs::path root = MOVEDEPTH_SOURCE_DIR;
  int train_configs = 0, profiles = 0;
  for (const fs::path& dir : {root / "configs", root / "configs" / "experiments", root / "configs" / "ablation"}) {
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string name = e.path().filename().string();
      if (e.path().extension() != ".yaml") continue;
      SCOPED_TRACE(e.path().string());
      if (name.rfind("train_", 0) == 0) {
        auto c = LoadTrainConfig(e.path().string());
        ASSERT_TRUE(c.ok()) << c.status().message();
        if (c->profile.find(".yaml") != std::string::npos) {
          auto p = LoadModelProfile((root / c->profile).string());
          EXPECT_TRUE(p.ok()) << c->profile << ": " << p.status().message();
        }
        ++train_configs;
      } else if (name.rfind("model_", 0) == 0) {
        auto p = LoadModelProfile(e.path().string());
        EXPECT_TRUE(p.ok()) << p.status().message();
        ++profiles;
      }
    }
  }
  EXPECT_GE(train_configs, 10);
  EXPECT_GE(profiles, 4);
}

}  // namespace
}  // namespace movedepth
