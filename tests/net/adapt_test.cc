// Adaptation to one video: it lowers the held-out loss, velocity supervision teaches PoseNet the
// distance travelled, a run that would make the model worse is rolled back, the same seed gives
// the same weights, and inputs that cannot teach anything are skipped with a reason.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "checkpoint.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/net/adaptation.h"
#include "movedepth/viz/synthetic_world.h"
#include "test_util.h"
#include "training_internal.h"
#include "training_internal.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

// A tiny randomly initialised model and a short synthetic drive whose speed ramps 4 -> 12 m/s.
struct TinySetup {
  TempDir dir;
  std::string model, drive;
  explicit TinySetup(std::vector<SpeedPhase> speeds = {{4.0, 0.0, 0.3}, {12.0, 1.2, 0.5}}, int frames = 20) {
    WriteText(dir / "tiny.yaml",
              "base: lite\nname: tiny\nwidth: 128\nheight: 64\nencoder_width: 0.125\ndecoder_width: 0.25\n"
              "num_bins: 8\nnum_groups: 4\nfpn_base: 4\nreg3d_base: 4\n");
    torch::manual_seed(3);
    net::MoveDepthModel m(LoadModelProfile(dir / "tiny.yaml").value());
    model = dir / "tiny.ckpt";
    EXPECT_TRUE(net::SaveCheckpoint(model, *m, false).ok());
    SynthConfig s;
    s.width = 128;
    s.height = 64;
    s.speed_profile = std::move(speeds);
    auto r = GenerateSyntheticSequence(s, 301, frames, dir / "drive");
    EXPECT_TRUE(r.ok()) << r.status().message();
    drive = r->drive_dir;
  }
  std::unique_ptr<FrameSource> Source() const {
    FrameSourceOptions o;
    o.path = drive;
    return OpenFrameSource(o).value();
  }
  AdaptFiles Files(const std::string& name) const {
    return {dir / (name + ".ckpt"), dir / (name + "_log.csv"), dir / (name + "_curve.png")};
  }
};

AdaptOptions TinyOptions() {
  AdaptOptions o;
  o.steps = 30;
  o.batch_size = 2;
  o.learning_rate = 1e-3;
  o.holdout_every = 4;
  o.validate_every = 10;
  // The spec's sigmoid: these runs test other parts on a fresh random model, whose depth is not at
  // the floor the tail is for (with the tail its velocity and pose runs are rolled back).
  o.disparity_linear_above = 0.0;
  // Points given to these runs are for the track check; the sparse term (on by default) is tested by
  // Train.SparseDepthTerm and Cli.AdaptWithTriangulatedTracks.
  o.sparse_depth_weight = 0.0;
  // The mechanisms' tests below choose among every check by the photometric loss (the defaults,
  // tracks among the averages, are set where a test asks for them).
  o.select_by = AdaptSelection::kPhotometric;
  o.select_average_only = false;
  return o;
}

std::vector<torch::Tensor> Parameters(const std::string& ckpt) {
  auto m = net::LoadCheckpoint(ckpt);
  EXPECT_TRUE(m.ok()) << m.status().message();
  std::vector<torch::Tensor> p;
  for (const auto& t : (*m)->parameters()) p.push_back(t.detach().to(torch::kFloat).clone());
  return p;
}

// Column `name` of the adaptation log (one value per logged step).
std::vector<double> LogColumn(const std::string& csv, const std::string& name) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  int col = 0;
  {
    std::stringstream h(line);
    std::string f;
    for (int i = 0; std::getline(h, f, ','); ++i) if (f == name) col = i;
  }
  std::vector<double> v;
  while (std::getline(in, line)) {
    std::stringstream r(line);
    std::string f;
    for (int i = 0; std::getline(r, f, ','); ++i) if (i == col) v.push_back(std::stod(f));
  }
  return v;
}

TEST(Adapt, VelocitySupervisionTeachesTheDistanceTravelled) {
  TinySetup t;
  AdaptOptions o = TinyOptions();
  o.velocity_weight = 1.0;
  o.velocity_start = 0.0;
  // The spec's 4-scale monocular loss: on this fresh tiny model the 1-scale default teaches the
  // distance more slowly (measured: 0.21 -> 0.20 -> 0.24 m after 10/20/30 steps, 0.08 m at 60); on
  // KITTI 0013 with the shipped model both settings take the held-out error 0.52 -> 0.02 m.
  o.mono_scales = 4;
  // 60 steps at lr 3e-4. At 30 steps and lr 1e-3 the run depended on the host's float rounding:
  // it taught the distance on an AVX-512 host and not on an AVX2 one (AMD EPYC, session 11, with
  // the same code: logged batches 0.216, 0.117, 0.164 m, held-out 0.267 -> 0.172 m).
  o.steps = 60;
  o.learning_rate = 3e-4;
  // With the trainer's augmentation, as before session 16: without it this fresh random model's
  // held-out photometric loss ends above the base's at the one check, so the run is rolled back
  // (the velocity error it taught is then not kept: 0.267 -> 0.267 m).
  o.flip_prob = 0.5;
  o.color_jitter_prob = 0.5;
  o.validate_every = o.steps;  // one check, at the end
  auto src = t.Source();
  auto a = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("with"), false);
  ASSERT_TRUE(a.ok()) << a.status().message();
  ASSERT_TRUE(a->skipped_reason.empty()) << a->skipped_reason;
  EXPECT_TRUE(a->velocity_supervised);
  EXPECT_EQ(a->speed_coverage, 1.0);
  // The speed ramps 4 -> 12 m/s (0.4 -> 1.2 m per frame); a fresh PoseNet's |t| barely follows.
  // On the training batches, |s |t| - v dt| falls as the term teaches it.
  const std::vector<double> err = LogColumn(t.Files("with").log_csv, "velocity_m");
  ASSERT_GE(err.size(), 3u);
  std::printf("velocity error on the logged batches:");
  for (double e : err) std::printf(" %.4f", e);
  std::printf(" m\n");
  EXPECT_GT(err.front(), 0.1);
  // Each logged value is one batch of two triplets, too noisy to judge by (0.05-0.33 m on one
  // run): the held-out triplets decide. Their error must halve, and the adaptation must be kept.
  ASSERT_TRUE(a->before.velocity_error_m && a->after.velocity_error_m);
  std::printf("held-out velocity error: %.4f -> %.4f m\n", *a->before.velocity_error_m, *a->after.velocity_error_m);
  EXPECT_GT(*a->before.velocity_error_m, 0.1);
  EXPECT_TRUE(a->adapted);
  if (a->adapted) {
    // The held-out triplets agree, and the checkpoint carries its metres per unit (its depth x
    // velocity_ratio is in metres).
    EXPECT_LT(*a->after.velocity_error_m, 0.5 * *a->before.velocity_error_m);
    auto m = net::LoadCheckpoint(t.Files("with").checkpoint);
    ASSERT_TRUE(m.ok());
    EXPECT_NEAR((*m)->profile().velocity_ratio, a->metres_per_unit, 1e-9 * a->metres_per_unit);
  }
}

TEST(Adapt, SameSeedSameWeightsAndFilesWritten) {
  TinySetup t;
  AdaptOptions o = TinyOptions();
  o.steps = 6;
  o.validate_every = 3;
  auto src = t.Source();
  auto a = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("a"), false);
  auto b = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("b"), false);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->steps, 6);
  EXPECT_EQ(a->held_out_curve.size(), 3u);  // base, step 3, step 6
  for (const char* f : {"a.ckpt", "a_log.csv", "a_curve.png"}) EXPECT_TRUE(std::filesystem::exists(t.dir / f)) << f;
  const auto pa = Parameters(t.Files("a").checkpoint), pb = Parameters(t.Files("b").checkpoint);
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) ASSERT_TRUE(torch::equal(pa[i], pb[i])) << "parameter " << i;
  EXPECT_DOUBLE_EQ(a->after.loss, b->after.loss);
}

// adapt.pose_weight: the given trajectory (here the drive's own ground truth) supervises PoseNet's
// forward pairs. The rotation part runs from the first step; the translation part waits for the
// velocity term: a run that ends before the term starts has the same training losses at any
// translation weight, one where it starts does not (the losses, not the kept checkpoints: these
// 4-step runs of a random model are rolled back to the base). Without poses the run says so and trains as
// without the option. (That training on the term lowers it: Train.PoseSupervisionTerm.)
TEST(Adapt, GivenPosesSupervisePoseNet) {
  TinySetup t;
  auto src = t.Source();
  std::vector<std::optional<Pose3>> poses;
  for (int i = 0; i < src->NumFrames(); ++i) poses.push_back(src->GroundTruthWorldFromCam(i));
  ASSERT_TRUE(poses[5].has_value());
  AdaptOptions o = TinyOptions();
  o.steps = 40;
  o.validate_every = 40;
  o.velocity_weight = 0.05;
  o.velocity_start = 0.25;
  o.pose_weight = 1.0;
  o.pose_rotation_weight = 1.0;
  o.pose_max_gap = 2;
  auto r = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("pose"), false, nullptr, &poses);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->pose_supervised_frames, src->NumFrames());
  const std::vector<double> steps = LogColumn(t.Files("pose").log_csv, "step");
  const std::vector<double> rot = LogColumn(t.Files("pose").log_csv, "pose_rotation_deg");
  const std::vector<double> tra = LogColumn(t.Files("pose").log_csv, "pose_translation_m");
  ASSERT_EQ(steps.size(), 4u);  // steps 10, 20, 30, 40
  for (size_t i = 0; i < steps.size(); ++i) EXPECT_GT(rot[i] * tra[i], 0.0) << "step " << steps[i];
  auto losses_at = [&](double translation_weight, double velocity_start, const std::string& name) {
    AdaptOptions q = o;
    q.steps = 4;
    q.validate_every = 2;
    q.pose_translation_weight = translation_weight;
    q.velocity_start = velocity_start;
    EXPECT_TRUE(AdaptModel(t.model, *src, 0, src->NumFrames(), {}, q, t.Files(name), false, nullptr, &poses).ok());
    const std::vector<double> loss = LogColumn(t.Files(name).log_csv, "loss");
    EXPECT_EQ(loss.size(), 2u) << name;  // steps 2 and 4
    return loss;
  };
  EXPECT_EQ(losses_at(1.0, 1.0, "late1"), losses_at(0.0, 1.0, "late0"));
  const std::vector<double> early1 = losses_at(1.0, 0.0, "early1"), early0 = losses_at(0.0, 0.0, "early0");
  EXPECT_NE(early1, early0);
  // The same run without poses: a note, no pose term, and the velocity-only run's weights.
  auto none = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("none"), false);
  ASSERT_TRUE(none.ok());
  EXPECT_GT(none->best_step, 0);
  EXPECT_EQ(none->pose_supervised_frames, 0);
  bool noted = false;
  for (const std::string& n : none->notes) noted |= n.find("pose_weight") != std::string::npos;
  EXPECT_TRUE(noted);
  for (double v : LogColumn(t.Files("none").log_csv, "pose_rotation_deg")) EXPECT_EQ(v, 0.0);
  o.pose_weight = 0;
  auto plain = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("plain"), false);
  ASSERT_TRUE(plain.ok());
  const auto pn = Parameters(t.Files("none").checkpoint), pp = Parameters(t.Files("plain").checkpoint);
  for (size_t i = 0; i < pn.size(); ++i) ASSERT_TRUE(torch::equal(pn[i], pp[i])) << "parameter " << i;
}

// adapt.flip_prob / adapt.color_jitter_prob reach the training batches: with both at 0 (the default) the run
// trains other weights than with the trainer's augmentation (0.5 each), from the same seed (which
// alone gives the same weights: SameSeedSameWeightsAndFilesWritten).
TEST(Adapt, AugmentationFollowsTheOptions) {
  TinySetup t;
  AdaptOptions o = TinyOptions();
  o.steps = 3;
  o.validate_every = 3;
  o.flip_prob = 0;
  o.color_jitter_prob = 0;
  auto src = t.Source();
  auto plain = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("plain"), false);
  o.flip_prob = 0.5;
  o.color_jitter_prob = 0.5;
  auto augmented = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("augmented"), false);
  ASSERT_TRUE(plain.ok() && augmented.ok());
  ASSERT_FALSE(plain->loss_curve.empty() || augmented->loss_curve.empty());
  EXPECT_NE(plain->loss_curve.back().second, augmented->loss_curve.back().second);  // the last step's loss
  if (plain->adapted && augmented->adapted) {  // a rollback would keep the base weights in both
    const auto pa = Parameters(t.Files("plain").checkpoint), pb = Parameters(t.Files("augmented").checkpoint);
    ASSERT_EQ(pa.size(), pb.size());
    bool same = true;
    for (size_t i = 0; i < pa.size(); ++i) same = same && torch::equal(pa[i], pb[i]);
    EXPECT_FALSE(same);
  }
  AdaptOptions bad;
  bad.flip_prob = 1.5;
  EXPECT_NE(bad.Validate("adapt").message().find("adapt.flip_prob"), std::string::npos);
  bad = AdaptOptions();
  bad.color_jitter_prob = -0.1;
  EXPECT_NE(bad.Validate("adapt").message().find("adapt.color_jitter_prob"), std::string::npos);
}

// adapt.freeze_pose_batch_norm: PoseNet's batch-norm statistics stay the base model's while its
// weights train; off, the steps' batches move them. The rest of the network moves in both.
TEST(Adapt, FrozenPoseBatchNormKeepsPoseNetsStatistics) {
  TinySetup t;
  auto src = t.Source();
  // Running means and variances of PoseNet's (pose_*) or the other modules' batch norms.
  auto statistics = [](const std::string& ckpt, bool pose) {
    auto m = net::LoadCheckpoint(ckpt);
    EXPECT_TRUE(m.ok()) << m.status().message();
    std::vector<torch::Tensor> v;
    for (const auto& kv : (*m)->named_buffers()) {
      const bool is_pose = kv.key().rfind("pose", 0) == 0;
      if (is_pose == pose && kv.key().find("running_") != std::string::npos) v.push_back(kv.value().to(torch::kFloat).clone());
    }
    return v;
  };
  auto same = [](const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
      if (!torch::equal(a[i], b[i])) return false;
    }
    return true;
  };
  const auto base_pose = statistics(t.model, true), base_rest = statistics(t.model, false);
  ASSERT_FALSE(base_pose.empty());
  ASSERT_FALSE(base_rest.empty());
  AdaptOptions o = TinyOptions();
  o.steps = 10;
  o.validate_every = 10;
  o.ema_decay = 0;  // the kept weights are the last step's, not an average of buffers
  int compared = 0;
  for (const bool freeze : {false, true}) {
    SCOPED_TRACE(freeze ? "frozen" : "training");
    o.freeze_pose_batch_norm = freeze;
    const std::string name = freeze ? "frozen" : "free";
    auto r = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files(name), false);
    ASSERT_TRUE(r.ok()) << r.status().message();
    if (!r->adapted) continue;  // rolled back: the checkpoint is the base, nothing to compare
    ++compared;
    EXPECT_EQ(same(statistics(t.Files(name).checkpoint, true), base_pose), freeze);
    EXPECT_FALSE(same(statistics(t.Files(name).checkpoint, false), base_rest));
  }
  EXPECT_EQ(compared, 2) << "a run was rolled back: the test needs both kept";
}

// adapt.pose_learning_rate_scale: adaptation's optimiser puts PoseNet's parameters (and only
// those) in a second group whose learning rate is the schedule's x the scale at every step; one
// Adam step then moves PoseNet's weights that much less than the same step at scale 1 and the
// rest the same; a negative scale is refused naming the key.
TEST(Adapt, PoseLearningRateScaleSetsPoseNetsSteps) {
  TempDir dir;
  WriteText(dir / "tiny.yaml",
            "base: lite\nname: tiny\nwidth: 128\nheight: 64\nencoder_width: 0.125\ndecoder_width: 0.25\n"
            "num_bins: 8\nnum_groups: 4\nfpn_base: 4\nreg3d_base: 4\n");
  const ModelProfile p = LoadModelProfile(dir / "tiny.yaml").value();
  AdaptOptions o;
  o.learning_rate = 1e-3;
  o.lr_schedule = AdaptSchedule::kCosine;
  o.steps = 10;
  auto step_once = [&](double scale) {
    torch::manual_seed(3);
    net::MoveDepthModel model(p);
    o.pose_learning_rate_scale = scale;
    std::unique_ptr<torch::optim::Adam> opt = net::training::AdaptationOptimizer(*model, o);
    EXPECT_EQ(opt->param_groups().size(), 2u);
    size_t pose = 0;
    for (const auto& kv : model->named_parameters()) pose += kv.key().rfind("pose", 0) == 0;
    EXPECT_EQ(opt->param_groups()[1].params().size(), pose);
    EXPECT_EQ(opt->param_groups()[0].params().size() + pose, model->parameters().size());
    net::training::SetAdaptationLearningRate(*opt, o, 4);
    auto lr = [&](int g) { return static_cast<torch::optim::AdamOptions&>(opt->param_groups()[g].options()).lr(); };
    EXPECT_DOUBLE_EQ(lr(0), o.LearningRateAt(4));
    EXPECT_DOUBLE_EQ(lr(1), o.LearningRateAt(4) * scale);
    std::vector<torch::Tensor> before;
    for (const auto& w : model->parameters()) before.push_back(w.detach().clone());
    opt->zero_grad();
    torch::Tensor loss = torch::zeros({});
    for (const auto& w : model->parameters()) loss = loss + w.sum();  // every gradient 1
    loss.backward();
    opt->step();
    std::map<std::string, double> moved;
    size_t i = 0;
    for (const auto& kv : model->named_parameters()) {
      const double d = (kv.value().detach() - before[i++]).abs().max().item<double>();
      double& m = moved[kv.key().rfind("pose", 0) == 0 ? "pose" : "rest"];
      m = std::max(m, d);
    }
    return moved;
  };
  const auto one = step_once(1.0), tenth = step_once(0.1);
  EXPECT_GT(one.at("pose"), 0.0);
  EXPECT_NEAR(tenth.at("pose"), 0.1 * one.at("pose"), 1e-3 * one.at("pose"));
  EXPECT_DOUBLE_EQ(tenth.at("rest"), one.at("rest"));
  EXPECT_DOUBLE_EQ(step_once(0.0).at("pose"), 0.0);
  AdaptOptions bad;
  bad.pose_learning_rate_scale = -1;
  EXPECT_NE(bad.Validate("adapt").message().find("adapt.pose_learning_rate_scale"), std::string::npos);
}

// adapt.ema_decay: the moving average of the weights is scored at every check beside the current
// weights, without changing the training itself, and the kept checkpoint is whichever scored lowest.
TEST(Adapt, WeightAverageIsScoredAndTheBestIsKept) {
  TinySetup t;
  auto src = t.Source();
  const auto base = Parameters(t.model);
  int average_kept = 0;
  // One step, one check: the average is 2/11 base + 9/11 step 1 (min(0.5, 2 / 11)). Larger steps
  // overshoot, where the average, nearer the base, scores lower.
  const double rates[] = {1e-3, 1e-2, 3e-2, 1e-1};
  for (int r = 0; r < 4; ++r) {
    const double lr = rates[r];
    SCOPED_TRACE("learning rate " + std::to_string(lr));
    AdaptOptions o = TinyOptions();
    o.steps = 1;
    o.validate_every = 1;
    o.learning_rate = lr;
    o.ema_decay = 0;  // off: the checks score the current weights only
    const std::string tag = std::to_string(r);
    auto plain = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("plain" + tag), false);
    o.ema_decay = 0.5;
    auto avg = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("avg" + tag), false);
    ASSERT_TRUE(plain.ok() && avg.ok()) << plain.status().message() << avg.status().message();
    // The training path is the same; the average has its own curve.
    EXPECT_EQ(plain->held_out_curve, avg->held_out_curve);
    EXPECT_EQ(plain->loss_curve, avg->loss_curve);
    EXPECT_TRUE(plain->held_out_average_curve.empty());
    ASSERT_EQ(avg->held_out_average_curve.size(), 1u);
    EXPECT_EQ(avg->held_out_average_curve[0].first, 1);
    const double base_loss = avg->held_out_curve.front().second, raw_loss = avg->held_out_curve.back().second,
                 avg_loss = avg->held_out_average_curve[0].second;
    EXPECT_NE(raw_loss, avg_loss);
    const double best = std::min({base_loss, raw_loss, avg_loss});
    EXPECT_EQ(avg->best_is_average, best == avg_loss && avg_loss < base_loss);
    EXPECT_EQ(avg->best_step, best < base_loss ? 1 : 0);
    // The checkpoint holds the weights that scored lowest, and the report re-scores them alike.
    EXPECT_NEAR(avg->after.photometric, best, 1e-6);
    const std::vector<double> logged = LogColumn(t.Files("avg" + tag).log_csv, "held_out_average");
    ASSERT_EQ(logged.size(), 1u);
    EXPECT_NEAR(logged[0], avg_loss, 1e-6);
    if (!avg->best_is_average || !plain->adapted) continue;
    ++average_kept;
    const auto step1 = Parameters(t.Files("plain" + tag).checkpoint), kept = Parameters(t.Files("avg" + tag).checkpoint);
    ASSERT_EQ(base.size(), kept.size());
    const double a = 2.0 / 11;
    for (size_t i = 0; i < kept.size(); ++i) {
      ASSERT_TRUE(torch::allclose(kept[i], a * base[i] + (1 - a) * step1[i], 1e-4, 1e-6)) << "parameter " << i;
    }
  }
  EXPECT_GT(average_kept, 0) << "no learning rate made the average the best weights";
  // Two steps, a check after each: step 2 and its check run after the average was swapped in and
  // out at the first check, so they see the current weights only if the swap restored them.
  {
    AdaptOptions o = TinyOptions();
    o.steps = 2;
    o.validate_every = 1;
    o.learning_rate = 1e-2;
    o.ema_decay = 0;
    auto plain = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("plain2"), false);
    o.ema_decay = 0.5;
    auto avg = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("avg2"), false);
    ASSERT_TRUE(plain.ok() && avg.ok());
    ASSERT_EQ(avg->held_out_curve.size(), 3u);  // base, step 1, step 2
    EXPECT_EQ(plain->held_out_curve, avg->held_out_curve);
    EXPECT_EQ(LogColumn(t.Files("plain2").log_csv, "loss"), LogColumn(t.Files("avg2").log_csv, "loss"));
    EXPECT_EQ(avg->held_out_average_curve.size(), 2u);
  }
  AdaptOptions bad;
  bad.ema_decay = 1.0;
  EXPECT_NE(bad.Validate("adapt").message().find("adapt.ema_decay"), std::string::npos);
}

// adapt.smoothness_weight reaches the monocular loss: the first step's loss (the base weights, the
// same batch) grows linearly with it, by the weight times the smoothness term.
TEST(Adapt, SmoothnessWeightReachesTheLoss) {
  TinySetup t;
  auto src = t.Source();
  const double weights[] = {0.0, 0.1, 0.2};
  double first_loss[3];
  for (int i = 0; i < 3; ++i) {
    AdaptOptions o = TinyOptions();
    o.steps = 1;
    o.validate_every = 1;
    o.smoothness_weight = weights[i];
    auto r = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("smooth" + std::to_string(i)), false);
    ASSERT_TRUE(r.ok()) << r.status().message();
    ASSERT_FALSE(r->loss_curve.empty());
    first_loss[i] = r->loss_curve.front().second;
  }
  const double d1 = first_loss[1] - first_loss[0], d2 = first_loss[2] - first_loss[0];
  EXPECT_GT(d1, 1e-6) << "the smoothness weight did not change the loss";
  EXPECT_NEAR(d2, 2 * d1, 1e-3 * std::abs(d1) + 1e-7);
  AdaptOptions bad;
  bad.smoothness_weight = -1e-3;
  EXPECT_NE(bad.Validate("adapt").message().find("adapt.smoothness_weight"), std::string::npos);
}

// adapt.lr_schedule cosine: from learning_rate down to 0 over the steps; the first update is the
// constant schedule's, later ones are smaller.
TEST(Adapt, CosineScheduleLowersTheLearningRate) {
  AdaptOptions o;
  o.steps = 400;
  o.learning_rate = 3e-4;
  EXPECT_DOUBLE_EQ(o.LearningRateAt(0), 3e-4);
  EXPECT_DOUBLE_EQ(o.LearningRateAt(399), 3e-4);  // constant by default
  o.lr_schedule = AdaptSchedule::kCosine;
  EXPECT_DOUBLE_EQ(o.LearningRateAt(0), 3e-4);
  EXPECT_NEAR(o.LearningRateAt(200), 1.5e-4, 1e-12);
  EXPECT_NEAR(o.LearningRateAt(100), 3e-4 * (1 + std::sqrt(0.5)) / 2, 1e-12);
  EXPECT_GT(o.LearningRateAt(399), 0.0);
  EXPECT_LT(o.LearningRateAt(399), 1e-8);
  for (int s = 1; s < 400; ++s) ASSERT_LT(o.LearningRateAt(s), o.LearningRateAt(s - 1));

  TinySetup t;
  auto src = t.Source();
  std::vector<std::pair<int, double>> curves[2];
  for (int k = 0; k < 2; ++k) {
    AdaptOptions a = TinyOptions();
    a.steps = 3;
    a.validate_every = 1;
    a.learning_rate = 1e-2;
    a.lr_schedule = k == 0 ? AdaptSchedule::kConstant : AdaptSchedule::kCosine;
    auto r = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, a, t.Files("schedule" + std::to_string(k)), false);
    ASSERT_TRUE(r.ok()) << r.status().message();
    curves[k] = r->held_out_curve;  // base, after step 1, 2, 3
  }
  ASSERT_EQ(curves[0].size(), 4u);
  ASSERT_EQ(curves[1].size(), 4u);
  EXPECT_DOUBLE_EQ(curves[0][1].second, curves[1][1].second);  // the same first update
  EXPECT_NE(curves[0][2].second, curves[1][2].second);         // then a smaller one
}

// adapt.select_average_only: the current weights are scored and logged, but only the moving
// average's checks can become the kept weights; the training is the same.
TEST(Adapt, SelectAverageOnlyKeepsTheAverage) {
  TinySetup t;
  auto src = t.Source();
  int raw_kept_by_default = 0, average_kept = 0;
  const double rates[] = {1e-3, 3e-3, 1e-2, 3e-2};
  for (int r = 0; r < 4; ++r) {
    SCOPED_TRACE("learning rate " + std::to_string(rates[r]));
    AdaptOptions o = TinyOptions();
    o.steps = 2;
    o.validate_every = 1;
    o.learning_rate = rates[r];
    o.ema_decay = 0.5;
    const std::string tag = std::to_string(r);
    auto both = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("both" + tag), false);
    o.select_average_only = true;
    auto avg = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("avgonly" + tag), false);
    ASSERT_TRUE(both.ok() && avg.ok()) << both.status().message() << avg.status().message();
    EXPECT_EQ(both->held_out_curve, avg->held_out_curve);
    EXPECT_EQ(both->held_out_average_curve, avg->held_out_average_curve);
    if (both->adapted && !both->best_is_average) ++raw_kept_by_default;
    if (!avg->adapted) continue;
    ++average_kept;
    EXPECT_TRUE(avg->best_is_average);
    // The kept weights are the lowest-scoring average among the checks.
    double lowest = std::numeric_limits<double>::infinity();
    for (const auto& c : avg->held_out_average_curve) lowest = std::min(lowest, c.second);
    EXPECT_NEAR(avg->after.photometric, lowest, 1e-6);
  }
  EXPECT_GT(raw_kept_by_default, 0) << "no rate kept the current weights by default: the option is not tested";
  EXPECT_GT(average_kept, 0);
}

TEST(Adapt, AWorseModelIsRolledBack) {
  TinySetup t;
  AdaptOptions o = TinyOptions();
  o.steps = 4;
  o.validate_every = 2;
  o.learning_rate = 1.0;  // wrecks the weights
  o.disparity_linear_above = 0.9;  // rolled back, the base's activation comes back with its weights
  auto src = t.Source();
  auto r = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, o, t.Files("bad"), false);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(r->rolled_back);
  EXPECT_FALSE(r->adapted);
  EXPECT_EQ(r->best_step, 0);
  EXPECT_FALSE(r->rollback_reason.empty());
  EXPECT_DOUBLE_EQ(r->after.photometric, r->before.photometric);
  // The written checkpoint holds the base weights.
  const auto base = Parameters(t.model), kept = Parameters(t.Files("bad").checkpoint);
  ASSERT_EQ(base.size(), kept.size());
  for (size_t i = 0; i < base.size(); ++i) ASSERT_TRUE(torch::equal(base[i], kept[i])) << "parameter " << i;
  EXPECT_EQ(net::LoadCheckpoint(t.Files("bad").checkpoint).value()->profile().disparity_linear_above, 0.0);
}

// adapt.track_check: points that the base model's own fused depth fits exactly (its depth at
// network pixel centres, in network units) make any change of the depth's shape a worse fit, so
// every check that lowers the held-out photometric loss is turned down and the base is kept;
// without the check the same run keeps trained weights. The held-out figures count the points of
// the held-out frames and score the base at ~0.
TEST(Adapt, TrackCheckKeepsWeightsThatAgreeWithTheTracks) {
  TinySetup t;
  auto src = t.Source();
  const int n = src->NumFrames();
  auto model = net::LoadCheckpoint(t.model);
  ASSERT_TRUE(model.ok()) << model.status().message();
  const ModelProfile& p = (*model)->profile();
  ASSERT_EQ(src->intrinsics().width, p.width);  // source pixels = network pixels
  ASSERT_EQ(src->intrinsics().height, p.height);
  auto seq = net::training::DecodeSequence(*src, 0, n, p);
  ASSERT_TRUE(seq.ok()) << seq.status().message();
  std::vector<net::training::Sequence> seqs;
  seqs.push_back(std::move(seq).value());
  std::vector<net::training::SampleRef> all;
  for (int i = 1; i + 1 < n; ++i) all.push_back({0, i});
  torch::Tensor depth;
  {
    torch::NoGradGuard ng;
    (*model)->eval();
    TrainConfig c;
    c.profile = p.name;
    const auto b = net::training::PlainBatch(seqs, all, torch::kCPU, ProfileIntrinsicsRule(p));
    depth = net::training::TrainingLosses(**model, b, c, 1 << 30).forward.depth_fuse.squeeze(1);  // B x H x W
  }
  SparseDepthFrames tracks(n);
  const AdaptOptions base_options = TinyOptions();
  int held_out_points = 0;
  for (int i = 1; i + 1 < n; ++i) {
    for (int y = 4; y < p.height; y += 8) {
      for (int x = 4; x < p.width; x += 8) {
        const float z = depth[i - 1][y][x].item<float>();
        tracks[i].push_back({static_cast<float>(x), static_cast<float>(y), z, 1.0f});
      }
    }
    if (i % base_options.holdout_every == base_options.holdout_every / 2) held_out_points += tracks[i].size();
  }
  int compared = 0;
  for (const double lr : {1e-3, 3e-3, 1e-2}) {
    SCOPED_TRACE("learning rate " + std::to_string(lr));
    AdaptOptions o = base_options;
    o.steps = 6;
    o.validate_every = 3;
    o.learning_rate = lr;
    o.track_check = false;
    const std::string tag = std::to_string(compared) + std::to_string(static_cast<int>(lr * 1e4));
    auto off = AdaptModel(t.model, *src, 0, n, {}, o, t.Files("off" + tag), false, &tracks);
    o.track_check = true;
    auto on = AdaptModel(t.model, *src, 0, n, {}, o, t.Files("on" + tag), false, &tracks);
    ASSERT_TRUE(off.ok() && on.ok()) << off.status().message() << on.status().message();
    EXPECT_FALSE(off->before.track_error_fused);  // no check: no figures
    EXPECT_EQ(off->track_rejected_checks, 0);
    ASSERT_TRUE(on->before.track_error_fused && on->after.track_error_fused);
    EXPECT_EQ(on->before.track_points, held_out_points);
    EXPECT_LT(*on->before.track_error_fused, 1e-4);
    EXPECT_EQ(on->held_out_curve, off->held_out_curve);  // the check does not change the training
    const std::vector<double> logged = LogColumn(t.Files("on" + tag).log_csv, "held_out_track");
    ASSERT_EQ(logged.size(), 2u);  // steps 3 and 6
    if (!off->adapted) continue;
    ++compared;
    for (double e : logged) EXPECT_GT(e, (1 + o.track_tolerance) * *on->before.track_error_fused);
    EXPECT_TRUE(on->rolled_back);
    EXPECT_EQ(on->best_step, 0);
    EXPECT_GT(on->track_rejected_checks, 0);
    EXPECT_NE(on->rollback_reason.find("held-out tracks"), std::string::npos) << on->rollback_reason;
    const auto base = Parameters(t.model), kept = Parameters(t.Files("on" + tag).checkpoint);
    ASSERT_EQ(base.size(), kept.size());
    for (size_t i = 0; i < base.size(); ++i) ASSERT_TRUE(torch::equal(base[i], kept[i])) << "parameter " << i;
  }
  EXPECT_GT(compared, 0) << "no learning rate adapted the tiny model";
  // adapt.select_by tracks, with points the base fits only roughly (its depth x a log-normal
  // factor per point) and a tolerance that admits every check: the kept weights are the check,
  // current or averaged, with the lowest logged track error among those that beat the base's
  // held-out photometric loss.
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.2f);
  for (auto& frame : tracks) {
    for (SparseDepthPoint& q : frame) q.depth_m *= std::exp(noise(rng));
  }
  AdaptOptions o = base_options;
  o.steps = 8;
  o.validate_every = 2;
  o.learning_rate = 3e-3;
  o.track_tolerance = 10;
  o.select_by = AdaptSelection::kTracks;
  auto sel = AdaptModel(t.model, *src, 0, n, {}, o, t.Files("select"), false, &tracks);
  ASSERT_TRUE(sel.ok()) << sel.status().message();
  ASSERT_TRUE(sel->before.track_error_fused);
  EXPECT_GT(*sel->before.track_error_fused, 0.05);
  const std::string log = t.Files("select").log_csv;
  const std::vector<double> steps = LogColumn(log, "step"), photo = LogColumn(log, "held_out_loss"),
                            track = LogColumn(log, "held_out_track"), photo_avg = LogColumn(log, "held_out_average"),
                            track_avg = LogColumn(log, "held_out_average_track");
  ASSERT_EQ(steps.size(), 4u);
  ASSERT_EQ(track_avg.size(), 4u);
  const double base_photo = sel->held_out_curve.front().second;
  int want_step = 0;
  bool want_average = false;
  double want_track = 1e9;
  for (size_t i = 0; i < steps.size(); ++i) {
    if (photo[i] < base_photo && track[i] < want_track) {
      want_track = track[i], want_step = steps[i], want_average = false;
    }
    if (photo_avg[i] < base_photo && track_avg[i] < want_track) {
      want_track = track_avg[i], want_step = steps[i], want_average = true;
    }
  }
  ASSERT_GT(want_step, 0) << "no check beat the base: nothing chosen";
  EXPECT_EQ(sel->best_step, want_step);
  EXPECT_EQ(sel->best_is_average, want_average);
  // Re-scored as it was checked (at step 2, the velocity term's start, too).
  EXPECT_NEAR(*sel->after.track_error_fused, want_track, 1e-4);
  // The defaults' rule (AdaptOptions{}): tracks among the averages only; the same training.
  EXPECT_EQ(AdaptOptions().select_by, AdaptSelection::kTracks);
  EXPECT_TRUE(AdaptOptions().select_average_only);
  o.select_average_only = true;
  auto sel_avg = AdaptModel(t.model, *src, 0, n, {}, o, t.Files("select_avg"), false, &tracks);
  ASSERT_TRUE(sel_avg.ok()) << sel_avg.status().message();
  EXPECT_EQ(sel_avg->held_out_curve, sel->held_out_curve);
  int want_avg_step = 0;
  double want_avg_track = 1e9;
  for (size_t i = 0; i < steps.size(); ++i) {
    if (photo_avg[i] < base_photo && track_avg[i] < want_avg_track) want_avg_track = track_avg[i], want_avg_step = steps[i];
  }
  ASSERT_GT(want_avg_step, 0) << "no average beat the base: nothing chosen";
  EXPECT_EQ(sel_avg->best_step, want_avg_step);
  EXPECT_TRUE(sel_avg->best_is_average);
  EXPECT_NEAR(*sel_avg->after.track_error_fused, want_avg_track, 1e-4);
  AdaptOptions bad;
  bad.track_tolerance = -1;
  EXPECT_NE(bad.Validate("adapt").message().find("adapt.track_tolerance"), std::string::npos);
}

TEST(Adapt, InputsThatCannotTeachAreSkipped) {
  TinySetup t;
  auto src = t.Source();
  const AdaptOptions o = TinyOptions();
  auto expect_skip = [&](Result<AdaptReport> r, const std::string& words, const std::string& name) {
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_NE(r->skipped_reason.find(words), std::string::npos) << r->skipped_reason;
    EXPECT_FALSE(r->adapted);
    EXPECT_FALSE(std::filesystem::exists(t.Files(name).checkpoint)) << name;
  };
  expect_skip(AdaptModel(t.model, *src, 0, 2, {}, o, t.Files("two"), false), "at least 3", "two");
  // A speed log that covers the first half of the frames only.
  const double mid = src->TimestampOf(src->NumFrames() / 2).value();
  auto half = [mid](double ts) -> std::optional<double> {
    if (ts < mid) return 8.0;
    return std::nullopt;
  };
  expect_skip(AdaptModel(t.model, *src, 0, src->NumFrames(), half, o, t.Files("half"), false), "does not cover", "half");
  // Standing still: by the known speed, and without speed by the images.
  TinySetup still({{0.0, 0.0, 10.0}}, 8);
  auto s2 = still.Source();
  expect_skip(AdaptModel(still.model, *s2, 0, s2->NumFrames(), {}, o, still.Files("still"), false), "static", "still");
  auto no_speed = [](double) -> std::optional<double> { return std::nullopt; };
  expect_skip(AdaptModel(still.model, *s2, 0, s2->NumFrames(), no_speed, o, still.Files("still2"), false), "static",
              "still2");
  // Bad options are errors naming the key.
  AdaptOptions bad = o;
  bad.steps = 0;
  auto e = AdaptModel(t.model, *src, 0, src->NumFrames(), {}, bad, t.Files("bad"), false);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("adapt.steps"), std::string::npos) << e.status().message();
}

// The shipped model on the sample drive: a few steps lower the held-out loss.
// The spec's 4-scale loss in float32, and the fast settings (the monocular loss at full
// resolution only, the default, with bfloat16 convolutions): both lower the held-out loss
// (measured in float32 with all four scales).
TEST(Adapt, ShippedModelOnTheSampleLowersHeldOutLoss) {
  const std::string root = MOVEDEPTH_SOURCE_DIR;
  TempDir dir;
  FrameSourceOptions so;
  so.path = root + "/data_samples/sample_drive/synth_sync";
  auto src = OpenFrameSource(so);
  ASSERT_TRUE(src.ok()) << src.status().message();
  for (const bool fast : {false, true}) {
    SCOPED_TRACE(fast ? "bf16, mono_scales 1" : "float32, mono_scales 4");
    AdaptOptions o;
    o.steps = 8;
    o.validate_every = 4;
    o.bf16 = fast;
    o.mono_scales = fast ? 1 : 4;
    o.disparity_linear_above = fast ? 0.9 : 0.0;  // the adapted checkpoint carries the activation it trained with
    const std::string name = fast ? "fast" : "spec";
    const AdaptFiles files{dir / (name + ".ckpt"), dir / (name + "_log.csv"), dir / (name + "_curve.png")};
    auto r = AdaptModel(root + "/data_samples/model_lite.ckpt", **src, 0, (*src)->NumFrames(), {}, o, files, false);
    ASSERT_TRUE(r.ok()) << r.status().message();
    ASSERT_TRUE(r->skipped_reason.empty()) << r->skipped_reason;
    EXPECT_TRUE(r->adapted) << r->rollback_reason;
    std::printf("%s: held-out loss %.4f -> %.4f (kept step %d)\n", name.c_str(), r->before.photometric,
                r->after.photometric, r->best_step);
    EXPECT_LT(r->after.photometric, r->before.photometric);
    EXPECT_GT(r->best_step, 0);
    auto kept = net::LoadCheckpoint(files.checkpoint);
    ASSERT_TRUE(kept.ok()) << kept.status().message();
    EXPECT_EQ((*kept)->profile().disparity_linear_above, o.disparity_linear_above);
  }
}

}  // namespace
}  // namespace movedepth
