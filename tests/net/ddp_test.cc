// Data-parallel training (c10d Gloo, 2 processes on this machine, a tiny profile): two ranks with
// batch 1 reproduce one process with batch 2, ranks stay identical, a resumed 2-rank run equals an
// uninterrupted one, and a lost or missing rank is a clear, bounded failure.
#include <gtest/gtest.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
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

// A port nobody listens on (ctest runs tests side by side, and other programs share the host): the
// kernel's pick for a socket bound to port 0, released again for the store to bind. A port derived
// from the pid once collided with a listening socket ("Address already in use", session 21).
int FreshPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof(a);
  int port = 0;
  if (fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
    port = ntohs(a.sin_port);
  }
  if (fd >= 0) ::close(fd);
  static int n = 0;
  return port > 0 ? port : 20000 + static_cast<int>((::getpid() * 7 + (n++) * 131) % 30000);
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

// The parameters of a checkpoint as stored (float64 runs keep float64), by name, in float64.
std::map<std::string, torch::Tensor> StoredParameters(const std::string& path) {
  std::map<std::string, torch::Tensor> out;
  auto m = net::LoadCheckpoint(path);  // verified, and the parameter names
  EXPECT_TRUE(m.ok()) << m.status().message();
  if (!m.ok()) return out;
  torch::serialize::InputArchive a;
  a.load_from(path);
  for (const auto& kv : (*m)->named_parameters(true)) {
    torch::Tensor t;
    a.read("model/" + kv.key(), t);
    out[kv.key()] = t;
  }
  return out;
}

struct WeightDifference {
  double global = INFINITY;  // |a - b| / |b| over all parameters (Frobenius norms)
  double worst = INFINITY;   // the largest per-tensor |a - b| / |b|
  std::string worst_name;    // ... which tensor, and its norm (near-zero tensors make large ratios)
  torch::ScalarType stored = torch::kFloat;  // how `a` stores its weights
};

WeightDifference Compare(const std::string& a, const std::string& b) {
  const auto pa = StoredParameters(a), pb = StoredParameters(b);
  WeightDifference r;
  if (pa.empty() || pa.size() != pb.size()) return r;
  r.worst = 0;
  r.stored = pa.begin()->second.scalar_type();
  double dd = 0, nn = 0;
  for (const auto& [name, xa] : pa) {
    const torch::Tensor x = xa.to(torch::kDouble), y = pb.at(name).to(torch::kDouble);
    const double ny = y.norm().item<double>(), d = (x - y).norm().item<double>();
    if (d / std::max(ny, 1e-300) > r.worst) {
      r.worst = d / std::max(ny, 1e-300);
      r.worst_name = name + " (norm " + std::to_string(ny) + ")";
    }
    dd += d * d;
    nn += ny * ny;
  }
  r.global = std::sqrt(dd / std::max(nn, 1e-300));
  return r;
}

std::string Fingerprint(const std::string& log) {
  std::smatch m;
  static const std::regex re("weights fingerprint ([-0-9.e+]+)");
  return std::regex_search(log, m, re) ? m[1].str() : "";
}

// 2 ranks x batch 1 against 1 process x batch 2, 3 plain SGD steps (Adam's first steps are nearly
// sign(gradient), so it would turn rounding noise on near-zero gradients into whole updates).
// In float64 the two are the same computation up to float64 rounding: that is the equivalence.
// In float32 they differ by rounding (sums in another order: batch 1 vs 2 kernels, the gradient
// average), which these few steps amplify by orders of magnitude (batch norm over tiny feature
// maps), as much as the same process with 2 threads instead of 1 differs from itself.
TEST(Ddp, TwoRanksEqualOneProcessWithTheCombinedBatch) {
  DdpSetup s;
  auto one_process = [&](const std::string& name, const std::string& extra, int threads) {
    const std::string out = s.dir / name;
    const std::string cmd = std::string(MOVEDEPTH_BINARY) + " train --no-progress --threads " + std::to_string(threads) +
                            " --config " + s.Config(name, 2, 3, 3, extra) + " --out " + out + " >" + out + ".log 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << Slurp(out + ".log");
    return out;
  };
  auto two_ranks = [&](const std::string& name, const std::string& extra) {
    const std::string out = s.dir / name;
    const auto [rc0, rc1] = s.TwoRanks(s.Config(name, 1, 3, 3, extra), out);
    EXPECT_EQ(rc0, 0) << Slurp(out + ".r0.log");
    EXPECT_EQ(rc1, 0) << Slurp(out + ".r1.log");
    // Both ranks report the same weights; only rank 0 wrote files.
    const std::string f0 = Fingerprint(Slurp(out + ".r0.log")), f1 = Fingerprint(Slurp(out + ".r1.log"));
    EXPECT_FALSE(f0.empty()) << Slurp(out + ".r0.log");
    EXPECT_EQ(f0, f1);
    EXPECT_TRUE(std::filesystem::exists(out + "/train_log.csv"));
    return out;
  };
  const std::string sgd = "optimizer: sgd\nlearning_rate: 0.05\n", f64 = sgd + "precision: float64\n";
  const std::string ref64 = one_process("ref64", f64, 1), ddp64 = two_ranks("ddp64", f64);
  const std::string ref32 = one_process("ref32", sgd, 1), ddp32 = two_ranks("ddp32", sgd);
  const std::string ref32t2 = one_process("ref32t2", sgd, 2);
  const WeightDifference d64 = Compare(ddp64 + "/last.ckpt", ref64 + "/last.ckpt");
  const WeightDifference d32 = Compare(ddp32 + "/last.ckpt", ref32 + "/last.ckpt");
  const WeightDifference floor32 = Compare(ref32t2 + "/last.ckpt", ref32 + "/last.ckpt");
  const WeightDifference f32_vs_64 = Compare(ref32 + "/last.ckpt", ref64 + "/last.ckpt");
  std::printf("2 ranks x batch 1 vs 1 process x batch 2, 3 SGD steps, weights differ by (all; worst tensor):\n"
              "  float64: %.3g; %.3g %s\n  float32: %.3g; %.3g %s\n"
              "  float32, 1 process, 2 threads vs 1: %.3g; %.3g %s\n  float32 vs float64, 1 process: %.3g\n",
              d64.global, d64.worst, d64.worst_name.c_str(), d32.global, d32.worst, d32.worst_name.c_str(),
              floor32.global, floor32.worst, floor32.worst_name.c_str(), f32_vs_64.global);
  EXPECT_EQ(d64.stored, torch::kDouble);  // the float64 runs kept float64 weights
  EXPECT_GT(f32_vs_64.global, 0.0);       // ... computed in float64, not float32 cast up
  EXPECT_LT(f32_vs_64.global, 1e-3);      // ... from the same initial weights
  EXPECT_LE(d64.global, 1e-6);
  EXPECT_LE(d64.worst, 1e-6);
  // float32: rounding only; measured 8e-8 .. 1.5e-4 over seeds 1, 2, 3, 5 (the thread-count
  // difference 5e-8 .. 1.3e-5 on the same seeds).
  EXPECT_LE(d32.global, 1e-3);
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
  const WeightDifference d = Compare(part + "/last.ckpt", full + "/last.ckpt");
  std::printf("resumed vs uninterrupted 2-rank run, 4 Adam steps: weights differ by %.3g (worst tensor %.3g)\n", d.global,
              d.worst);
  EXPECT_LE(d.worst, 1e-6);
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
