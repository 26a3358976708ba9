// End-to-end tests of the `movedepth` binary: help, the reconstruct skeleton, and bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "test_util.h"

namespace movedepth {
namespace {

using testing::TempDir;
using testing::WriteText;

struct CliRun {
  int code = -1;
  std::string out, err;
};

CliRun Movedepth(const std::string& args, const TempDir& tmp) {
  const std::string cmd = std::string(MOVEDEPTH_BINARY) + " " + args + " >" + (tmp / "stdout") +
                          " 2>" + (tmp / "stderr");
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  r.out = slurp(tmp / "stdout");
  r.err = slurp(tmp / "stderr");
  return r;
}

int CountLines(const std::string& s) {
  return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

void WriteImageFolder(const std::string& dir, int n) {
  std::filesystem::create_directories(dir);
  for (int i = 0; i < n; ++i) {
    cv::Mat img(48, 160, CV_8UC3, cv::Scalar(i * 20, 100, 200 - i * 10));
    char name[32];
    std::snprintf(name, sizeof(name), "/%04d.png", i);
    cv::imwrite(dir + name, img);
  }
  WriteText(dir + "/intrinsics.yaml", "fx: 92.8\nfy: 92.2\ncx: 79.5\ncy: 23.5\nwidth: 160\nheight: 48\n");
}

TEST(Cli, HelpListsSubcommands) {
  TempDir tmp;
  CliRun r = Movedepth("--help", tmp);
  EXPECT_EQ(r.code, 0);
  for (const char* sub : {"reconstruct", "info", "groundtruth", "synth"}) {
    EXPECT_NE(r.out.find(sub), std::string::npos) << sub;
    CliRun h = Movedepth(std::string(sub) + " --help", tmp);
    EXPECT_EQ(h.code, 0) << sub;
    EXPECT_NE(h.out.find(sub), std::string::npos) << sub;
    EXPECT_NE(h.out.find(std::string(sub) == "info" ? "--input" : "--out"), std::string::npos) << sub;
  }
  EXPECT_NE(Movedepth("", tmp).code, 0);  // a subcommand is required
}

TEST(Cli, ReconstructImageFolderWritesSummaryAndLog) {
  TempDir tmp;
  WriteImageFolder(tmp / "seq", 6);
  CliRun r = Movedepth("reconstruct --input " + (tmp / "seq") + " --out " + (tmp / "out"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(tmp / "out/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 6);
  EXPECT_EQ(s["input"]["kind"], "image_folder");
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/run.log"));
  EXPECT_FALSE(std::filesystem::exists(tmp / "out/run.log.partial"));
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/config_effective.yaml"));
  // Re-running into the now non-empty folder needs --overwrite.
  CliRun again = Movedepth("reconstruct --input " + (tmp / "seq") + " --out " + (tmp / "out"), tmp);
  EXPECT_NE(again.code, 0);
  EXPECT_EQ(CountLines(again.err), 1) << again.err;
  EXPECT_NE(again.err.find("--overwrite"), std::string::npos);
  CliRun over = Movedepth("reconstruct --overwrite --no-progress --max-frames 3 --input " +
                           (tmp / "seq") + " --out " + (tmp / "out"), tmp);
  EXPECT_EQ(over.code, 0) << over.err;
  std::ifstream in2(tmp / "out/summary.json");
  EXPECT_EQ(nlohmann::json::parse(in2)["frames"], 3);
}

// Each bad input: exit code non-zero, exactly one line on stderr naming the problem, and no
// summary that looks like a finished run.
TEST(Cli, BadInputsFailWithOneClearLine) {
  TempDir tmp;
  WriteImageFolder(tmp / "good", 4);
  WriteImageFolder(tmp / "corrupt", 5);
  WriteText(tmp / "corrupt/0002.png", "not a png");
  WriteText(tmp / "junk.mp4", "not a video");
  WriteText(tmp / "junk.yaml", "fx: 1\nfy: 1\ncx: 0\ncy: 0\nwidth: 160\nheight: 48\n");
  std::filesystem::create_directories(tmp / "empty");
  WriteText(tmp / "bad.yaml", "input:\n  on_bad_frame: explode\n");
  WriteText(tmp / "afile", "x");
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"--input " + (tmp / "missing") + " --out " + (tmp / "o1"), "input does not exist"},
      {"--input " + (tmp / "empty") + " --out " + (tmp / "o2"), "not a KITTI raw drive"},
      {"--input " + (tmp / "corrupt") + " --out " + (tmp / "o3"), "0002.png"},
      {"--input " + (tmp / "junk.mp4") + " --out " + (tmp / "o4"), "cannot open video"},
      {"--input " + (tmp / "good") + " --out " + (tmp / "afile/sub"), "cannot create output folder"},
      {"--input " + (tmp / "good") + " --config " + (tmp / "bad.yaml") + " --out " + (tmp / "o5"),
       "'input.on_bad_frame' = 'explode'"},
      {"--input " + (tmp / "good") + " --model " + (tmp / "m.pt") + " --out " + (tmp / "o6"),
       "no depth network"},
      {"--input " + (tmp / "good") + " --kind kitti_raw --out " + (tmp / "o7"),
       "calib_cam_to_cam.txt"},
  };
  for (const Case& c : cases) {
    CliRun r = Movedepth("reconstruct --no-progress " + c.args, tmp);
    EXPECT_NE(r.code, 0) << c.args;
    EXPECT_EQ(CountLines(r.err), 1) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << "\n" << r.err;
  }
  for (const char* o : {"o1", "o2", "o3", "o4", "o5", "o6", "o7"}) {
    EXPECT_FALSE(std::filesystem::exists(tmp / (std::string(o) + "/summary.json"))) << o;
    EXPECT_FALSE(std::filesystem::exists(tmp / (std::string(o) + "/run.log"))) << o;
  }
  // With on_bad_frame = skip the corrupt frame is skipped with a warning and the run completes.
  WriteText(tmp / "skip.yaml", "input:\n  on_bad_frame: skip\n");
  CliRun skip = Movedepth("reconstruct --no-progress --config " + (tmp / "skip.yaml") + " --input " +
                           (tmp / "corrupt") + " --out " + (tmp / "o8"), tmp);
  ASSERT_EQ(skip.code, 0) << skip.err;
  EXPECT_NE(skip.err.find("skipping bad frame"), std::string::npos);
  std::ifstream in(tmp / "o8/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 4);
  EXPECT_EQ(s["frames_skipped"].size(), 1u);
}

// The README's main job on the committed sample (the stages this build has).
TEST(Cli, ReconstructsTheSample) {
  TempDir tmp;
  const std::string sample = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  CliRun r = Movedepth("reconstruct --no-progress --input " + sample + " --out " + (tmp / "out"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(tmp / "out/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 36);
  EXPECT_EQ(s["input"]["kind"], "kitti_raw");
  EXPECT_NEAR(s["mean_frame_interval_s"].get<double>(), 0.1, 1e-6);
}

TEST(Cli, SynthWritesASequence) {
  TempDir tmp;
  CliRun r = Movedepth("synth --no-progress --seed 4 --frames 3 --width 160 --height 64 --out " +
                           (tmp / "s"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(tmp / "s/synth_sync/synth.json"));
  CliRun again = Movedepth("synth --no-progress --frames 3 --out " + (tmp / "s"), tmp);
  EXPECT_NE(again.code, 0);
  EXPECT_NE(again.err.find("--overwrite"), std::string::npos);
  CliRun zero = Movedepth("synth --no-progress --frames 0 --out " + (tmp / "z"), tmp);
  EXPECT_NE(zero.code, 0);
  EXPECT_EQ(CountLines(zero.err), 1) << zero.err;
}

TEST(Cli, InfoDescribesRealDrive) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  TempDir tmp;
  CliRun r = Movedepth("info --input " + testing::KittiDriveDir(), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("kitti_raw"), std::string::npos);
  EXPECT_NE(r.out.find("frames:      144"), std::string::npos) << r.out;
}

TEST(Cli, GroundTruthExportOnRealDrive) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  TempDir tmp;
  CliRun r = Movedepth("groundtruth --input " + testing::KittiDriveDir() + " --out " + (tmp / "gt"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(tmp / "gt/groundtruth.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["depth_maps"], 25);
  EXPECT_EQ(j["poses"], 144);
  EXPECT_EQ(j["depth_convention"], "lidar_forward");
  const cv::Mat d = cv::imread(tmp / "gt/depth/0000000005.png", cv::IMREAD_ANYDEPTH);
  ASSERT_FALSE(d.empty());
  EXPECT_EQ(d.type(), CV_16U);
  EXPECT_GT(cv::countNonZero(d), 15000);
}

}  // namespace
}  // namespace movedepth
