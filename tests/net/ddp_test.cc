// Data-parallel training (c10d Gloo, 2 processes on this machine, a tiny profile): two ranks with
// batch 1 reproduce one process with batch 2, ranks stay identical, a resumed 2-rank run equals an
// uninterrupted one, and a lost or missing rank is a clear, bounded failure.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include "checkpoint.h"
#include "movedepth/viz/synthetic_world.h"
#include "test_util.h"
#include "tiny_training_data.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

std::string Slurp(const std::string& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A port of its own per test process (ctest runs tests side by side).
int FreshPort() {
  static int n = 0;
  return 20000 + static_cast<int>((::getpid() * 7 + (n++) * 131) % 30000);
}

struct DdpSetup {
  TempDir dir;
  std::string sequences;
  DdpSetup() {
    for (const std::string& d : testing::WriteTinyTrainingData(dir)) sequences += "  - " + d + "\n";
  }
  // A train YAML: `batch` per rank.
  std::string Config(const std::string& name, int batch, int steps, int checkpoint_every, const std::string& extra = "") {
    const std::string path = dir / (name + ".yaml");
    WriteText(path, "profile: " + (dir / "tiny.yaml") + "\nsequences:\n" + sequences +
                        "batch_size: " + std::to_string(batch) + "\nsteps: " + std::to_string(steps) +
                        "\ncheckpoint_every: " + std::to_string(checkpoint_every) +
                        "\nlog_every: 1\nthreads: 1\nloader_threads: 1\nlr_step: 1000\nsync_batch_norm: true\n"
                        "velocity_warmup_steps: 1\nseed: 5\n" + extra);
    return path;
  }
  // Runs both ranks (rank 1 in the background); returns their exit codes, output in <out>.rN.log.
  std::pair<int, int> TwoRanks(const std::string& config, const std::string& out, const std::string& extra = "") {
    const std::string master = "127.0.0.1:" + std::to_string(FreshPort());
    auto cmd = [&](int r) {
      return std::string(MOVEDEPTH_BINARY) + " train --no-progress --config " + config + " --out " + out +
             " --world-size 2 --rank " + std::to_string(r) + " --master " + master + " --dist-timeout 60 " + extra +
             " >" + out + ".r" + std::to_string(r) + ".log 2>&1; echo $? >" + out + ".r" + std::to_string(r) + ".rc";
    };
    const std::string script = "(" + cmd(1) + ") & " + cmd(0) + "; wait";
    std::system(script.c_str());
    return {std::atoi(Slurp(out + ".r0.rc").c_str()), std::atoi(Slurp(out + ".r1.rc").c_str())};
  }
};

// {max over tensors of |a - b| / |b|, |a - b| / |b| over all parameters} (Frobenius norms).
std::pair<double, double> RelativeDifferences(const std::string& a, const std::string& b) {
  auto ma = net::LoadCheckpoint(a);
  auto mb = net::LoadCheckpoint(b);
  EXPECT_TRUE(ma.ok()) << ma.status().message();
  EXPECT_TRUE(mb.ok()) << mb.status().message();
  if (!ma.ok() || !mb.ok()) return {INFINITY, INFINITY};
  auto pb = (*mb)->named_parameters(true);
  double worst = 0, dd = 0, nn = 0;
  for (const auto& kv : (*ma)->named_parameters(true)) {
    const torch::Tensor& x = kv.value();
    const torch::Tensor& y = pb[kv.key()];
    const double ny = y.norm().item<double>(), d = (x - y).norm().item<double>();
    worst = std::max(worst, d / std::max(ny, 1e-12));
    dd += d * d;
    nn += ny * ny;
  }
  return {worst, std::sqrt(dd / std::max(nn, 1e-30))};
}

std::string Fingerprint(const std::string& log) {
  std::smatch m;
  static const std::regex re("weights fingerprint ([-0-9.e+]+)");
  return std::regex_search(log, m, re) ? m[1].str() : "";
}

// Plain SGD here: Adam's first steps are nearly sign(gradient), so rounding noise on near-zero
// gradients flips whole updates (one process with 1 vs 2 threads differs by 9e-6 of the weights
// after one Adam step); SGD shows whether the averaged gradient is the combined batch's.
TEST(Ddp, TwoRanksEqualOneProcessWithTheCombinedBatch) {
  DdpSetup s;
  const std::string sgd = "optimizer: sgd\nlearning_rate: 0.05\n";
  const std::string ref = s.dir / "ref";
  const std::string one = std::string(MOVEDEPTH_BINARY) + " train --no-progress --config " +
                          s.Config("ref", 2, 3, 3, sgd) + " --out " + ref + " >" + ref + ".log 2>&1";
  ASSERT_EQ(std::system(one.c_str()), 0) << Slurp(ref + ".log");
  const std::string ddp = s.dir / "ddp";
  const auto [rc0, rc1] = s.TwoRanks(s.Config("ddp", 1, 3, 3, sgd), ddp);
  ASSERT_EQ(rc0, 0) << Slurp(ddp + ".r0.log");
  ASSERT_EQ(rc1, 0) << Slurp(ddp + ".r1.log");
  // Both ranks report the same weights; only rank 0 wrote files.
  const std::string f0 = Fingerprint(Slurp(ddp + ".r0.log")), f1 = Fingerprint(Slurp(ddp + ".r1.log"));
  ASSERT_FALSE(f0.empty()) << Slurp(ddp + ".r0.log");
  EXPECT_EQ(f0, f1);
  const auto [worst, global] = RelativeDifferences(ddp + "/last.ckpt", ref + "/last.ckpt");
  std::printf("2 ranks x batch 1 vs 1 process x batch 2, 3 SGD steps: weights differ by %.3g (all), %.3g (worst tensor)\n",
              global, worst);
  // Measured: 5.7e-6 of all weights (the same run with 2 threads instead of 1 differs by 1.7e-7;
  // without synchronised batch norm the ranks would not even agree with each other).
  EXPECT_LE(global, 1e-4);
  // The 2-rank log's losses are the global batch's (rank 0 logs the mean over ranks).
  EXPECT_TRUE(std::filesystem::exists(ddp + "/train_log.csv"));
}

TEST(Ddp, ResumedTwoRankRunEqualsUninterrupted) {
  DdpSetup s;
  const std::string cfg = s.Config("r", 1, 4, 2);
  const std::string full = s.dir / "full", part = s.dir / "part";
  auto rc = s.TwoRanks(cfg, full);
  ASSERT_EQ(rc.first, 0) << Slurp(full + ".r0.log");
  ASSERT_EQ(rc.second, 0) << Slurp(full + ".r1.log");
  rc = s.TwoRanks(cfg, part, "--max-steps 2");
  ASSERT_EQ(rc.first, 0) << Slurp(part + ".r0.log");
  ASSERT_EQ(rc.second, 0) << Slurp(part + ".r1.log");
  rc = s.TwoRanks(cfg, part, "--resume");
  ASSERT_EQ(rc.first, 0) << Slurp(part + ".r0.log");
  ASSERT_EQ(rc.second, 0) << Slurp(part + ".r1.log");
  const auto [worst, global] = RelativeDifferences(part + "/last.ckpt", full + "/last.ckpt");
  std::printf("resumed vs uninterrupted 2-rank run, 4 Adam steps: weights differ by %.3g (worst tensor %.3g)\n", global, worst);
  EXPECT_LE(worst, 1e-6);
  EXPECT_EQ(Fingerprint(Slurp(part + ".r0.log")), Fingerprint(Slurp(full + ".r0.log")));
}

TEST(Ddp, LostRankStopsTheOtherWithItsName) {
  DdpSetup s;
  const std::string cfg = s.Config("k", 1, 100000, 100000);
  const std::string out = s.dir / "kill";
  const std::string master = "127.0.0.1:" + std::to_string(FreshPort());
  auto cmd = [&](int r) {
    return std::string(MOVEDEPTH_BINARY) + " train --no-progress --config " + cfg + " --out " + out +
           " --world-size 2 --rank " + std::to_string(r) + " --master " + master + " --dist-timeout 20 >" + out +
           ".r" + std::to_string(r) + ".log 2>&1";
  };
  // Rank 1 in the background (exec: $! is the train process); rank 0 too, its exit code and
  // finish time recorded.
  const std::string start = "(exec " + cmd(1) + ") & echo $! >" + out + ".pid1; (" + cmd(0) + "; echo $? >" + out +
                            ".rc0; date +%s.%N >" + out + ".t0) &";
  ASSERT_EQ(std::system(start.c_str()), 0);
  struct KillLeftovers {  // whatever happens, no rank outlives the test
    std::string out;
    ~KillLeftovers() { std::system(("pkill -9 -f -- '--out " + out + " ' 2>/dev/null").c_str()); }
  } cleanup{out};
  // Wait until training runs (rank 0 logs every step), then kill rank 1.
  const auto t_start = std::chrono::steady_clock::now();
  while (!std::filesystem::exists(out + "/train_log.csv")) {
    ASSERT_LT(std::chrono::steady_clock::now() - t_start, std::chrono::seconds(120)) << Slurp(out + ".r0.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const std::string pid1 = Slurp(out + ".pid1");
  std::system(("kill -9 " + pid1).c_str());
  const auto t_kill = std::chrono::steady_clock::now();
  while (!std::filesystem::exists(out + ".t0")) {
    ASSERT_LT(std::chrono::steady_clock::now() - t_kill, std::chrono::seconds(60)) << "rank 0 hangs";
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_NE(std::atoi(Slurp(out + ".rc0").c_str()), 0);
  const std::string log = Slurp(out + ".r0.log");
  EXPECT_NE(log.find("rank 0 of 2 lost rank 1"), std::string::npos) << log;
  std::printf("rank 0 stopped %.1f s after rank 1 was killed (timeout 20 s)\n", waited);
  EXPECT_LT(waited, 30.0);
}

TEST(Ddp, RankThatNeverJoinsIsNamedWithinTheTimeout) {
  DdpSetup s;
  const std::string out = s.dir / "alone";
  const auto t0 = std::chrono::steady_clock::now();
  const std::string cmd = std::string(MOVEDEPTH_BINARY) + " train --no-progress --config " + s.Config("a", 1, 2, 2) +
                          " --out " + out + " --world-size 2 --rank 0 --master 127.0.0.1:" +
                          std::to_string(FreshPort()) + " --dist-timeout 3 >" + out + ".log 2>&1";
  const int status = std::system(cmd.c_str());
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_NE(status, 0);
  const std::string log = Slurp(out + ".log");
  EXPECT_NE(log.find("not every rank joined within 3 s"), std::string::npos) << log;
  EXPECT_LT(took, 30.0);
  EXPECT_FALSE(std::filesystem::exists(out + "/last.ckpt"));
}

}  // namespace
}  // namespace movedepth
