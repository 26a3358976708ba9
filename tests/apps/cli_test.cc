// End-to-end tests of the `movedepth` binary: help, the reconstruct skeleton, and bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "movedepth/core/cpu_info.h"
#include "movedepth/core/depth_calibration.h"
#include "movedepth/net/depth_estimator.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/kitti.h"
#include "movedepth/core/sources.h"
#include "movedepth/core/synth_layout.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/fusion.h"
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

// A tiny randomly initialised model: the pipeline, not the depth quality, is under test here.
// `reconstruct` of the first `frames` frames of the committed sample with the shipped model, no
// videos; append the --set / --out flags.
std::string ShippedSampleReconstruct(int frames) {
  return "reconstruct --no-progress --max-frames " + std::to_string(frames) + " --input " + std::string(MOVEDEPTH_SOURCE_DIR) +
         "/data_samples/sample_drive/synth_sync --model " + std::string(MOVEDEPTH_SOURCE_DIR) +
         "/data_samples/model_lite.ckpt --set render.depth_video=false --set render.flythrough=false";
}

// The value in column `name` of a CSV row, given its header line; -1 where there is no such column.
double CsvColumn(const std::string& header, const std::string& row, const std::string& name) {
  std::stringstream hs(header), ls(row);
  std::string h, v;
  while (std::getline(hs, h, ',') && std::getline(ls, v, ',')) {
    if (h == name) return std::stod(v);
  }
  return -1.0;
}

nlohmann::json ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

std::string TinyModel(const TempDir& tmp) {
  const std::string path = tmp / "tiny.ckpt";
  if (std::filesystem::exists(path)) return path;
  WriteText(tmp / "tiny.yaml",
            "base: lite\nname: tiny\nwidth: 128\nheight: 64\nencoder_width: 0.125\ndecoder_width: 0.25\n"
            "num_bins: 8\nnum_groups: 4\nfpn_base: 4\nreg3d_base: 4\n");
  auto est = DepthEstimator::Create(LoadModelProfile(tmp / "tiny.yaml").value(), 1, {2});
  EXPECT_TRUE(est.ok());
  EXPECT_TRUE((*est)->Save(path).ok());
  return path;
}

TEST(Cli, HelpListsSubcommands) {
  TempDir tmp;
  CliRun r = Movedepth("--help", tmp);
  EXPECT_EQ(r.code, 0);
  for (const char* sub : {"reconstruct", "info", "groundtruth", "synth", "render", "export", "eval-traj", "bench"}) {
    EXPECT_NE(r.out.find(sub), std::string::npos) << sub;
    CliRun h = Movedepth(std::string(sub) + " --help", tmp);
    EXPECT_EQ(h.code, 0) << sub;
    EXPECT_NE(h.out.find(sub), std::string::npos) << sub;
    const std::string flag = std::string(sub) == "info" ? "--input" : std::string(sub) == "export" ? "--cloud" : "--out";
    EXPECT_NE(h.out.find(flag), std::string::npos) << sub;
  }
  EXPECT_NE(Movedepth("", tmp).code, 0);  // a subcommand is required
}

// movedepth bench: every stage timed, the stages add up to the end-to-end time, the allocator
// mode is reported (MOVEDEPTH_MALLOC=off keeps glibc's defaults), bad flags are one clear line.
TEST(Cli, BenchTimesEveryStage) {
  TempDir tmp;
  const std::string model = TinyModel(tmp);
  const CliRun r = Movedepth("bench --model " + model + " --iterations 3 --warmup 1 --threads 1 --out " +
                                 (tmp / "bench.json"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("end to end: median"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("[bench] profile tiny"), std::string::npos) << r.err;
  std::ifstream in(tmp / "bench.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  double sum = 0;
  for (const char* stage : {"input", "mono", "pose", "mvs_features", "cost_volume", "unet3d", "upsample",
                            "uncertainty_fusion", "output"}) {
    ASSERT_TRUE(j["stages_ms"].contains(stage)) << stage;
    EXPECT_GE(j["stages_ms"][stage]["mean"].get<double>(), 0.0) << stage;
    sum += j["stages_ms"][stage]["mean"].get<double>();
    EXPECT_NE(r.out.find(stage), std::string::npos) << stage;
  }
  const double total = j["end_to_end_ms"]["mean"].get<double>();
  EXPECT_GT(total, 0.0);
  EXPECT_NEAR(sum, total, 0.2 * total + 0.5);
  EXPECT_EQ(j["iterations"], 3);
  const std::string mode = j["allocator"];
  EXPECT_TRUE(mode == "retain" || mode == "unsupported") << mode;  // sanitizers bring their own malloc
  // The CPU the figures come from, as this process sees it.
  ASSERT_TRUE(j.contains("cpu")) << j.dump();
  EXPECT_FALSE(j["cpu"]["model"].get<std::string>().empty());
#if defined(__x86_64__)  // the test's own view of the CPU, not DescribeCpu's
  EXPECT_EQ(j["cpu"]["avx2"].get<bool>(), __builtin_cpu_supports("avx2") != 0);
  EXPECT_EQ(j["cpu"]["avx512f"].get<bool>(), __builtin_cpu_supports("avx512f") != 0);
  EXPECT_EQ(j["cpu"]["avx512_bf16"].get<bool>(), __builtin_cpu_supports("avx512bf16") != 0);
#endif
  EXPECT_NE(r.err.find("[bench] CPU "), std::string::npos) << r.err;
  // One timed pair of `bench` with `env` before the binary (and `launcher` before it); stderr to
  // `err`. Returns the JSON it wrote.
  auto bench = [&](const std::string& env, const std::string& err, const std::string& launcher = "") {
    const std::string cmd = env + launcher + std::string(MOVEDEPTH_BINARY) + " bench --model " + model +
                            " --iterations 1 --warmup 0 --threads 1 --no-progress --out " + (tmp / "b.json") +
                            " >/dev/null 2>" + err;
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    return ReadJsonFile(tmp / "b.json");
  };
  EXPECT_EQ(bench("MOVEDEPTH_MALLOC=off ", "/dev/null")["allocator"], "off");
  // libgomp's spin count (core/thread_wait.h): set by a restart where the user left it alone, kept
  // where the user chose it. libgomp itself shows what it read (OMP_DISPLAY_ENV, printed while it
  // loads): a setenv without the restart would leave it at its default of 300000.
  struct OmpCase {
    std::string env, report, libgomp;
  };
  for (const OmpCase& c : {OmpCase{"env -u GOMP_SPINCOUNT -u OMP_WAIT_POLICY ", "GOMP_SPINCOUNT=3000", "'3000'"},
                           OmpCase{"env -u OMP_WAIT_POLICY GOMP_SPINCOUNT=77 ", "GOMP_SPINCOUNT=77", "'77'"},
                           OmpCase{"env -u GOMP_SPINCOUNT OMP_WAIT_POLICY=passive ", "OMP_WAIT_POLICY=passive",
                                   "'0'"}}) {
    EXPECT_EQ(bench(c.env + "OMP_DISPLAY_ENV=VERBOSE ", tmp / "omp.err")["openmp_wait"], c.report) << c.env;
    std::ifstream e(tmp / "omp.err");
    const std::string err((std::istreambuf_iterator<char>(e)), {});
    EXPECT_NE(err.find("GOMP_SPINCOUNT = " + c.libgomp), std::string::npos) << c.env << "\n" << err;
  }
  // Started through the dynamic loader, /proc/self/exe is the loader: no restart (it would run the
  // loader with the program's arguments), libgomp's default stays and the report says so. (Under
  // LeakSanitizer a loader-started process reports the loader's own dl-open allocation as a leak.)
  const std::string loader = "/lib64/ld-linux-x86-64.so.2";
  if (std::filesystem::exists(loader)) {
    EXPECT_EQ(bench("env -u GOMP_SPINCOUNT -u OMP_WAIT_POLICY ASAN_OPTIONS=detect_leaks=0 ", "/dev/null",
                    loader + " ")["openmp_wait"],
              "libgomp default");
  }
  for (const std::string& bad : {std::string("bench --profile lite --iterations 0"),
                                 "bench --profile lite --model " + model, std::string("bench --profile huge")}) {
    const CliRun b = Movedepth(bad, tmp);
    EXPECT_EQ(b.code, 1) << bad;
    EXPECT_NE(b.err.find("movedepth: error:"), std::string::npos) << bad << ": " << b.err;
  }
}

TEST(Cli, ReconstructImageFolderWritesSummaryAndLog) {
  TempDir tmp;
  WriteImageFolder(tmp / "seq", 6);
  const std::string model = " --model " + TinyModel(tmp);
  CliRun r = Movedepth("reconstruct --input " + (tmp / "seq") + model + " --out " + (tmp / "out"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(tmp / "out/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 6);
  EXPECT_EQ(s["input"]["kind"], "image_folder");
  // The host its timings come from (core/cpu_info.h), as this process sees it.
  const CpuInfo cpu = DescribeCpu();
  EXPECT_EQ(s["cpu"]["model"], cpu.model);
  EXPECT_EQ(s["cpu"]["avx512f"], cpu.avx512f);
  EXPECT_EQ(s["cpu"]["avx512_bf16"], cpu.avx512_bf16);
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/run.log"));
  EXPECT_FALSE(std::filesystem::exists(tmp / "out/run.log.partial"));
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/config_effective.yaml"));
  // Re-running into the now non-empty folder needs --overwrite.
  CliRun again = Movedepth("reconstruct --input " + (tmp / "seq") + model + " --out " + (tmp / "out"), tmp);
  EXPECT_NE(again.code, 0);
  EXPECT_EQ(CountLines(again.err), 1) << again.err;
  EXPECT_NE(again.err.find("--overwrite"), std::string::npos);
  // --overwrite removes the earlier run's outputs (a shorter run leaves none of its extra frames)
  // and nothing else.
  ASSERT_TRUE(std::filesystem::exists(tmp / "out/depth/000005.png"));
  WriteText(tmp / "out/my_notes.txt", "mine");
  CliRun over = Movedepth("reconstruct --overwrite --no-progress --max-frames 3 --input " +
                           (tmp / "seq") + model + " --out " + (tmp / "out"), tmp);
  EXPECT_EQ(over.code, 0) << over.err;
  std::ifstream in2(tmp / "out/summary.json");
  EXPECT_EQ(nlohmann::json::parse(in2)["frames"], 3);
  // One frame: it works, and says that only the monocular prior was possible.
  CliRun one = Movedepth("reconstruct --no-progress --max-frames 1 --input " + (tmp / "seq") + model + " --out " +
                             (tmp / "out_one"), tmp);
  EXPECT_EQ(one.code, 0) << one.err;
  EXPECT_NE(one.err.find("only one frame"), std::string::npos) << one.err;
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/depth/000002.png"));
  EXPECT_FALSE(std::filesystem::exists(tmp / "out/depth/000003.png"));
  EXPECT_FALSE(std::filesystem::exists(tmp / "out/uncertainty/000005.png"));
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/my_notes.txt"));
  // A user speed log gives the folder (which has no speed of its own) a metric scale: 5 m/s over
  // the 0.5 s of six frames at 10 frames/s is 2.5 m.
  WriteText(tmp / "speed.csv", "timestamp_s,speed_mps\n0.0,5.0\n1.0,5.0\n");
  CliRun sp = Movedepth("reconstruct --no-progress --speed-csv " + (tmp / "speed.csv") + " --input " + (tmp / "seq") +
                            model + " --out " + (tmp / "out_speed"), tmp);
  ASSERT_EQ(sp.code, 0) << sp.err;
  std::ifstream in3(tmp / "out_speed/summary.json");
  const nlohmann::json s3 = nlohmann::json::parse(in3);
  EXPECT_EQ(s3["scale_source"], "speed");
  EXPECT_NEAR(s3["distance_m"].get<double>(), 2.5, 0.1);
  WriteText(tmp / "bad_speed.csv", "0.0,5.0\n0.5,-1\n");
  CliRun bs = Movedepth("reconstruct --no-progress --speed-csv " + (tmp / "bad_speed.csv") + " --input " +
                            (tmp / "seq") + model + " --out " + (tmp / "out_bad_speed"), tmp);
  EXPECT_NE(bs.code, 0);
  EXPECT_NE(bs.err.find("bad_speed.csv:2: speed -1 m/s is negative"), std::string::npos) << bs.err;
  EXPECT_FALSE(std::filesystem::exists(tmp / "out_bad_speed/summary.json"));
}

// info --decode reports every corrupt frame, not only the first.
TEST(Cli, InfoDecodeListsEveryCorruptFrame) {
  TempDir tmp;
  WriteImageFolder(tmp / "seq", 6);
  WriteText(tmp / "seq/0001.png", "not a png");
  WriteText(tmp / "seq/0004.png", "not a png either");
  CliRun r = Movedepth("info --decode --input " + (tmp / "seq"), tmp);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("4 frames OK, 2 failed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("0001.png"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("0004.png"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("2 frame(s) cannot be decoded"), std::string::npos) << r.err;
}

// libpng's own complaint ("libpng error: IDAT: CRC error") comes after our message, behind a
// header; during reconstruct it goes to run.log only.
TEST(Cli, LibraryMessagesStayBehindOurs) {
  TempDir tmp;
  WriteImageFolder(tmp / "seq", 6);
  for (int i = 0; i < 6; ++i) {  // textured frames: a large IDAT chunk to corrupt
    cv::Mat img(48, 160, CV_8UC3);
    cv::randu(img, 0, 255);
    char name[32];
    std::snprintf(name, sizeof(name), "/%04d.png", i);
    cv::imwrite(tmp / "seq" + name, img);
  }
  {
    std::fstream f(tmp / "seq/0002.png", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(std::filesystem::file_size(tmp / "seq/0002.png") / 2));
    f.write("corrupted bytes!", 16);
  }
  CliRun info = Movedepth("info --decode --input " + (tmp / "seq"), tmp);
  EXPECT_NE(info.code, 0);
  const size_t ours = info.err.find("movedepth: error:");
  const size_t header = info.err.find("movedepth: messages from libraries:");
  const size_t lib = info.err.find("libpng");
  ASSERT_NE(ours, std::string::npos) << info.err;
  ASSERT_NE(lib, std::string::npos) << info.err;
  EXPECT_LT(ours, header) << info.err;
  EXPECT_LT(header, lib) << info.err;
  EXPECT_NE(info.err.find("  | libpng"), std::string::npos) << info.err;

  CliRun rec = Movedepth("reconstruct --no-progress --input " + (tmp / "seq") + " --model " + TinyModel(tmp) +
                             " --set input.on_bad_frame=skip --out " + (tmp / "out"),
                         tmp);
  ASSERT_EQ(rec.code, 0) << rec.err;
  EXPECT_EQ(rec.err.find("libpng"), std::string::npos) << rec.err;
  std::ifstream log(tmp / "out/run.log");
  const std::string text(std::istreambuf_iterator<char>(log), {});
  EXPECT_NE(text.find("libpng"), std::string::npos) << text;
}

// A video that stops decoding long before the frame count its container announces is an error
// (on_bad_frame: stop) or a recorded gap (skip), never a complete-looking short run.
TEST(Cli, TruncatedVideoIsNotSilentlyShort) {
  TempDir tmp;
  {
    cv::VideoWriter w(tmp / "t.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(160, 48));
    ASSERT_TRUE(w.isOpened());
    cv::Mat texture(48, 300, CV_8UC3);
    cv::randu(texture, 0, 255);
    for (int i = 0; i < 36; ++i) w << texture(cv::Rect(3 * i, 0, 160, 48)).clone();
  }
  std::filesystem::resize_file(tmp / "t.avi", std::filesystem::file_size(tmp / "t.avi") / 4);
  WriteText(tmp / "k.yaml", "fx: 92.8\nfy: 92.2\ncx: 79.5\ncy: 23.5\nwidth: 160\nheight: 48\n");
  const std::string args = "reconstruct --no-progress --input " + (tmp / "t.avi") + " --calib " + (tmp / "k.yaml") +
                           " --model " + TinyModel(tmp);
  CliRun stop = Movedepth(args + " --out " + (tmp / "out_stop"), tmp);
  EXPECT_NE(stop.code, 0);
  EXPECT_NE(stop.err.find("but announced 36 frames"), std::string::npos) << stop.err;
  EXPECT_FALSE(std::filesystem::exists(tmp / "out_stop/summary.json"));
  CliRun skip = Movedepth(args + " --set input.on_bad_frame=skip --out " + (tmp / "out_skip"), tmp);
  ASSERT_EQ(skip.code, 0) << skip.err;
  std::ifstream in(tmp / "out_skip/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  ASSERT_EQ(s["frames_skipped"].size(), 1u);
  EXPECT_EQ(s["frames_skipped"][0]["count"].get<int>() + s["frames"].get<int>(), 36);
}

TEST(Cli, AdaptAloneAndInsideReconstruct) {
  TempDir tmp;
  // A textured scene panning 3 pixels a frame (a flat colour change would count as static).
  WriteImageFolder(tmp / "seq", 6);
  cv::Mat texture(48, 200, CV_8UC3);
  cv::randu(texture, 0, 255);
  for (int i = 0; i < 6; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "/%04d.png", i);
    cv::imwrite((tmp / "seq") + name, texture(cv::Rect(3 * i, 0, 160, 48)).clone());
  }
  const std::string model = TinyModel(tmp);
  const std::string small = " --no-progress --set adapt.holdout_every=2 --set adapt.batch_size=2 --set adapt.validate_every=1";
  CliRun a = Movedepth("adapt --input " + (tmp / "seq") + " --model " + model + " --out " + (tmp / "ad/m.ckpt") +
                           " --steps 2" + small, tmp);
  ASSERT_EQ(a.code, 0) << a.err;
  for (const char* f : {"ad/m.ckpt", "ad/m_log.csv", "ad/m_loss_curve.png", "ad/m_report.json"}) {
    EXPECT_TRUE(std::filesystem::exists(tmp / f)) << f;
  }
  std::ifstream rin(tmp / "ad/m_report.json");
  const nlohmann::json rep = nlohmann::json::parse(rin);
  EXPECT_EQ(rep["steps"], 2);
  EXPECT_EQ(rep["velocity_supervised"], false);  // an image folder has no speed
  // The output exists now: replacing it needs --overwrite; the base model is never the output.
  CliRun again = Movedepth("adapt --input " + (tmp / "seq") + " --model " + model + " --out " + (tmp / "ad/m.ckpt") + small, tmp);
  EXPECT_NE(again.code, 0);
  EXPECT_NE(again.err.find("--overwrite"), std::string::npos) << again.err;
  CliRun self = Movedepth("adapt --overwrite --input " + (tmp / "seq") + " --model " + model + " --out " + model + small, tmp);
  EXPECT_NE(self.code, 0);
  EXPECT_NE(self.err.find("never overwritten"), std::string::npos) << self.err;
  // A static video: a clear one-line error, nothing written.
  std::filesystem::create_directories(tmp / "still");
  for (int i = 0; i < 5; ++i) {
    cv::imwrite(tmp / ("still/" + std::to_string(1000 + i) + ".png"), cv::Mat(48, 160, CV_8UC3, cv::Scalar(90, 100, 110)));
  }
  std::filesystem::copy_file(tmp / "seq/intrinsics.yaml", tmp / "still/intrinsics.yaml");
  CliRun st = Movedepth("adapt --input " + (tmp / "still") + " --model " + model + " --out " + (tmp / "st.ckpt") + small, tmp);
  EXPECT_NE(st.code, 0);
  EXPECT_EQ(CountLines(st.err), 1) << st.err;
  EXPECT_NE(st.err.find("adaptation skipped"), std::string::npos) << st.err;
  EXPECT_NE(st.err.find("static"), std::string::npos) << st.err;
  EXPECT_FALSE(std::filesystem::exists(tmp / "st.ckpt"));
  // reconstruct --adapt: the adapted model, its log and curve in the output folder, the report in
  // summary.json.
  CliRun r = Movedepth("reconstruct --adapt --set adapt.steps=2" + small + " --input " + (tmp / "seq") + " --model " +
                           model + " --out " + (tmp / "out"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream sin(tmp / "out/summary.json");
  const nlohmann::json s = nlohmann::json::parse(sin);
  ASSERT_TRUE(s["adaptation"].is_object());
  EXPECT_EQ(s["adaptation"]["steps"], 2);
  EXPECT_TRUE(s["adaptation"]["held_out_before"]["loss"].is_number());
  for (const char* f : {"out/adapt/model.ckpt", "out/adapt/log.csv", "out/adapt/loss_curve.png"}) {
    EXPECT_TRUE(std::filesystem::exists(tmp / f)) << f;
  }
  bool listed = false;
  for (const auto& st2 : s["stages"]) listed |= st2["stage"] == "adapt";
  EXPECT_TRUE(listed);
}

// adapt.sparse_depth_weight: reconstruct --adapt first runs the front end with the base model
// (writing nothing), triangulates its feature tracks and hands them to the adaptation, whose
// report counts them and whose log has the three sparse terms; `movedepth adapt` does the same;
// without the geometry the term is off with a warning.
TEST(Cli, AdaptWithTriangulatedTracks) {
  TempDir tmp;
  const std::string common = ShippedSampleReconstruct(12) +
                             " --adapt --set adapt.steps=2 --set adapt.batch_size=2 --set adapt.validate_every=1"
                             " --set adapt.sparse_depth_weight=0.5";
  CliRun r = Movedepth(common + " --out " + (tmp / "out"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json a = ReadJsonFile(tmp / "out/summary.json")["adaptation"];
  EXPECT_GT(a["sparse_depth_points"].get<int>(), 12 * 20) << a.dump(2);
  EXPECT_GE(a["sparse_depth_frames"].get<int>(), 8);
  EXPECT_LE(a["sparse_depth_frames"].get<int>(), 12);
  std::ifstream log_in(tmp / "out/adapt/log.csv");
  std::string header, row;
  std::getline(log_in, header);
  std::getline(log_in, row);
  EXPECT_NE(header.find("sparse_mono,sparse_mvs,sparse_fuse"), std::string::npos) << header;
  // The first step's sparse mono term is in its column and positive.
  EXPECT_GT(CsvColumn(header, row, "sparse_mono"), 0.0) << row;
  const Result<std::string> run_log = ReadFileBytes(tmp / "out/run.log");
  ASSERT_TRUE(run_log.ok()) << run_log.status().message();
  EXPECT_NE(run_log->find("adaptation pre-pass"), std::string::npos);
  // movedepth adapt runs the same pre-pass.
  CliRun alone = Movedepth("adapt --no-progress --input " + std::string(MOVEDEPTH_SOURCE_DIR) +
                               "/data_samples/sample_drive/synth_sync --model " + std::string(MOVEDEPTH_SOURCE_DIR) +
                               "/data_samples/model_lite.ckpt --out " + (tmp / "alone/m.ckpt") +
                               " --steps 2 --set input.max_frames=12 --set adapt.batch_size=2"
                               " --set adapt.validate_every=1 --set adapt.sparse_depth_weight=0.5",
                           tmp);
  ASSERT_EQ(alone.code, 0) << alone.err;
  EXPECT_EQ(ReadJsonFile(tmp / "alone/m_report.json")["sparse_depth_points"], a["sparse_depth_points"]);
  // The pre-pass has its own corner budget (adapt.pre_pass_max_features): the front end's
  // (geometry.max_features) does not move it, and with 0 it follows the front end's.
  CliRun own = Movedepth(common + " --set geometry.max_features=48 --out " + (tmp / "own"), tmp);
  ASSERT_EQ(own.code, 0) << own.err;
  EXPECT_EQ(ReadJsonFile(tmp / "own/summary.json")["adaptation"]["sparse_depth_points"], a["sparse_depth_points"]);
  CliRun follows = Movedepth(
      common + " --set geometry.max_features=48 --set adapt.pre_pass_max_features=0 --out " + (tmp / "follows"), tmp);
  ASSERT_EQ(follows.code, 0) << follows.err;
  EXPECT_LT(ReadJsonFile(tmp / "follows/summary.json")["adaptation"]["sparse_depth_points"].get<int>(),
            a["sparse_depth_points"].get<int>() / 2);
  CliRun off = Movedepth(common + " --set geometry.enabled=false --out " + (tmp / "off"), tmp);
  ASSERT_EQ(off.code, 0) << off.err;
  EXPECT_EQ(ReadJsonFile(tmp / "off/summary.json")["adaptation"]["sparse_depth_points"], 0);
  const Result<std::string> off_log = ReadFileBytes(tmp / "off/run.log");
  ASSERT_TRUE(off_log.ok()) << off_log.status().message();
  EXPECT_NE(off_log->find("need geometry.enabled"), std::string::npos);
  // The track check (on by default) scores the held-out frames with the same points; with it and
  // the sparse term off there is no pre-pass.
  const nlohmann::json before = a["held_out_before"], after = a["held_out_after"];
  EXPECT_GT(before["track_points"].get<int>(), 0) << a.dump(2);
  EXPECT_GT(before["track_error_fused"].get<double>(), 0.0);
  EXPECT_GT(after["track_error_mono"].get<double>(), 0.0);
  EXPECT_NE(header.find("held_out_track,held_out_average_track"), std::string::npos) << header;
  CliRun plain = Movedepth(ShippedSampleReconstruct(12) +
                               " --adapt --set adapt.steps=2 --set adapt.batch_size=2 --set adapt.validate_every=1"
                               " --set adapt.track_check=false --set adapt.sparse_depth_weight=0 --out " + (tmp / "plain"),
                           tmp);
  ASSERT_EQ(plain.code, 0) << plain.err;
  const nlohmann::json p = ReadJsonFile(tmp / "plain/summary.json")["adaptation"];
  EXPECT_EQ(p["sparse_depth_points"], 0);
  EXPECT_TRUE(p["held_out_before"]["track_error_fused"].is_null());
  const Result<std::string> plain_log = ReadFileBytes(tmp / "plain/run.log");
  ASSERT_TRUE(plain_log.ok());
  EXPECT_EQ(plain_log->find("adaptation pre-pass"), std::string::npos);
  EXPECT_TRUE(a["sparse_depth_supervised"].get<bool>());
  EXPECT_EQ(a["flow_points"], 0);
  EXPECT_FALSE(a["flow_points_supervised"].get<bool>());
  // adapt.flow_points_weight: the pre-pass's optical-flow points join as their own term (the MVS
  // and fused depths); the tracks' count is unchanged. adapt.geometric_source_pose: the pre-pass's
  // trajectory poses the frames for the cost volume.
  CliRun flow = Movedepth(common + " --set adapt.flow_points_weight=0.5 --set adapt.geometric_source_pose=true"
                                   " --set adapt.max_frame_gap=2 --out " + (tmp / "flow"), tmp);
  ASSERT_EQ(flow.code, 0) << flow.err;
  const nlohmann::json fa = ReadJsonFile(tmp / "flow/summary.json")["adaptation"];
  EXPECT_EQ(fa["sparse_depth_points"], a["sparse_depth_points"]);
  EXPECT_GT(fa["flow_points"].get<int64_t>(), 1000) << fa.dump(2);
  EXPECT_GE(fa["flow_points_frames"].get<int>(), 4);
  EXPECT_TRUE(fa["flow_points_supervised"].get<bool>());
  EXPECT_EQ(fa["geometric_source_frames"], 12);
  std::ifstream flow_log_in(tmp / "flow/adapt/log.csv");
  std::string flow_header, flow_row;
  std::getline(flow_log_in, flow_header);
  std::getline(flow_log_in, flow_row);
  EXPECT_EQ(CsvColumn(header, row, "points_mvs"), 0.0) << "off by default";
  EXPECT_GT(CsvColumn(flow_header, flow_row, "points_mvs"), 0.0) << flow_row;
  EXPECT_GT(CsvColumn(flow_header, flow_row, "points_fuse"), 0.0) << flow_row;
  const Result<std::string> flow_run_log = ReadFileBytes(tmp / "flow/run.log");
  ASSERT_TRUE(flow_run_log.ok());
  EXPECT_NE(flow_run_log->find("adaptation pre-pass, optical flow:"), std::string::npos);
}

// adapt.sparse_depth_needs_speed: the sample's frames as an image folder have no speed, so with it
// on the sparse term stays off with a note (the track check still scores the held-out frames); by
// default (off) the term runs without speed.
TEST(Cli, SparseDepthTermWaitsForTheSpeed) {
  TempDir tmp;
  WriteText(tmp / "intrinsics.yaml", "fx: 371.2\nfy: 368.64\ncx: 319.5\ncy: 95.5\nwidth: 640\nheight: 192\nfps: 10\n");
  const std::string common = "reconstruct --no-progress --max-frames 12 --input " + std::string(MOVEDEPTH_SOURCE_DIR) +
                             "/data_samples/sample_drive/synth_sync/image_02/data --calib " + (tmp / "intrinsics.yaml") +
                             " --model " + std::string(MOVEDEPTH_SOURCE_DIR) +
                             "/data_samples/model_lite.ckpt --set render.depth_video=false --set render.flythrough=false"
                             " --adapt --set adapt.steps=2 --set adapt.batch_size=2 --set adapt.validate_every=1"
                             " --set adapt.sparse_depth_weight=0.5";
  auto first_sparse_mono = [&](const std::string& dir) {
    std::ifstream in(tmp / (dir + "/adapt/log.csv"));
    std::string header, row;
    std::getline(in, header);
    std::getline(in, row);
    return CsvColumn(header, row, "sparse_mono");
  };
  CliRun gated = Movedepth(common + " --set adapt.sparse_depth_needs_speed=true --out " + (tmp / "gated"), tmp);
  ASSERT_EQ(gated.code, 0) << gated.err;
  const nlohmann::json g = ReadJsonFile(tmp / "gated/summary.json")["adaptation"];
  EXPECT_EQ(g["velocity_supervised"], false);
  EXPECT_GT(g["sparse_depth_points"].get<int>(), 0) << g.dump(2);
  EXPECT_FALSE(g["sparse_depth_supervised"].get<bool>());
  EXPECT_NE(g["notes"].dump().find("sparse_depth_needs_speed"), std::string::npos) << g["notes"].dump();
  EXPECT_EQ(first_sparse_mono("gated"), 0.0);
  EXPECT_TRUE(g["held_out_after"]["track_error_fused"].is_number());
  CliRun ungated = Movedepth(common + " --out " + (tmp / "ungated"), tmp);
  ASSERT_EQ(ungated.code, 0) << ungated.err;
  EXPECT_TRUE(ReadJsonFile(tmp / "ungated/summary.json")["adaptation"]["sparse_depth_supervised"].get<bool>());
  EXPECT_GT(first_sparse_mono("ungated"), 0.0);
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
  WriteText(tmp / "norm.yaml", "fx: 0.58\nfy: 1.92\ncx: 0.5\ncy: 0.5\nwidth: 160\nheight: 48\n");
  WriteText(tmp / "far.csv", "timestamp_s,speed_mps\n1000,10\n1001,10\n");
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
       "m.pt: checkpoint does not exist"},
      {"--input " + (tmp / "good") + " --model " + TinyModel(tmp) + " --profile paper --out " + (tmp / "o9"),
       "model profile is 'tiny' but 'paper' was asked for"},
      {"--input " + (tmp / "good") + " --out " + (tmp / "o10"), "--model"},
      {"--input " + (tmp / "good") + " --kind kitti_raw --out " + (tmp / "o7"),
       "calib_cam_to_cam.txt"},
      // Flags go through the YAML's ranges (they used to be ignored or to hang).
      {"--input " + (tmp / "good") + " --threads 100000 --out " + (tmp / "o11"), "'threads' = 100000 is out of range"},
      {"--input " + (tmp / "good") + " --max-frames -1 --out " + (tmp / "o12"), "'input.max_frames' = -1 is out of range"},
      {"--input " + (tmp / "good") + " --camera -2 --out " + (tmp / "o13"), "'input.camera' = -2 is out of range"},
      {"--input " + (tmp / "good") + " --set mapping.min_depth_m=50 --out " + (tmp / "o14"), "max_depth"},
      // Normalised intrinsics and a speed log on another clock were accepted silently.
      {"--input " + (tmp / "good") + " --calib " + (tmp / "norm.yaml") + " --out " + (tmp / "o15"), "implausible intrinsics"},
      {"--input " + (tmp / "good") + " --speed-csv " + (tmp / "far.csv") + " --out " + (tmp / "o16"), "no overlap"},
  };
  for (const Case& c : cases) {
    const bool has_model = c.args.find("--model") != std::string::npos || c.expect == "--model";
    CliRun r = Movedepth("reconstruct --no-progress " + c.args + (has_model ? "" : " --model " + TinyModel(tmp)), tmp);
    EXPECT_NE(r.code, 0) << c.args;
    EXPECT_EQ(CountLines(r.err), 1) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << "\n" << r.err;
  }
  for (const char* o : {"o1", "o2", "o3", "o4", "o5", "o6", "o7", "o9", "o10", "o11", "o12", "o13", "o14", "o15", "o16"}) {
    EXPECT_FALSE(std::filesystem::exists(tmp / (std::string(o) + "/summary.json"))) << o;
    EXPECT_FALSE(std::filesystem::exists(tmp / (std::string(o) + "/run.log"))) << o;
  }
  // With on_bad_frame = skip the corrupt frame is skipped with a warning and the run completes.
  WriteText(tmp / "skip.yaml", "input:\n  on_bad_frame: skip\n");
  CliRun skip = Movedepth("reconstruct --no-progress --config " + (tmp / "skip.yaml") + " --input " +
                           (tmp / "corrupt") + " --model " + TinyModel(tmp) + " --out " + (tmp / "o8"), tmp);
  ASSERT_EQ(skip.code, 0) << skip.err;
  EXPECT_NE(skip.err.find("skipping bad frame"), std::string::npos);
  std::ifstream in(tmp / "o8/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 4);
  EXPECT_EQ(s["frames_skipped"].size(), 1u);
}

// geometry.cost_volume: the frames the geometry posed get their multi-view depth again with the
// geometric pose, counted in summary.json; without it none do.
TEST(Cli, GeometricPoseCanDriveTheCostVolume) {
  TempDir tmp;
  // The shipped model: a random one's poses are too far from the tracks' for the geometry to take over.
  const std::string common = ShippedSampleReconstruct(10);
  CliRun on = Movedepth(common + " --set geometry.cost_volume=true --out " + (tmp / "on"), tmp);
  ASSERT_EQ(on.code, 0) << on.err;
  CliRun off = Movedepth(common + " --out " + (tmp / "off"), tmp);
  ASSERT_EQ(off.code, 0) << off.err;
  const nlohmann::json g_on = ReadJsonFile(tmp / "on/summary.json")["geometry"],
                       g_off = ReadJsonFile(tmp / "off/summary.json")["geometry"];
  EXPECT_GE(g_on["frames_from_geometry"].get<int>(), 3) << g_on.dump();
  EXPECT_GE(g_on["cost_volumes_with_geometric_pose"].get<int>(), g_on["frames_from_geometry"].get<int>());
  EXPECT_LE(g_on["cost_volumes_with_geometric_pose"].get<int>(), 9);
  EXPECT_EQ(g_off["cost_volumes_with_geometric_pose"].get<int>(), 0);
  // The depth of a geometric frame differs (its cost volume warped with another pose).
  auto d_on = ReadDepthPng(tmp / "on/depth/000009.png"), d_off = ReadDepthPng(tmp / "off/depth/000009.png");
  ASSERT_TRUE(d_on.ok() && d_off.ok());
  EXPECT_GT(cv::norm(*d_on, *d_off, cv::NORM_L1), 0.0);
}

// network.depth_output: the depth PNGs and the map follow the setting, and summary.json says which
// depth was used; a bad value is an error naming the key.
TEST(Cli, DepthOutputPicksTheWrittenDepth) {
  TempDir tmp;
  const std::string common = ShippedSampleReconstruct(6);
  CliRun fused = Movedepth(common + " --out " + (tmp / "fused"), tmp);
  ASSERT_EQ(fused.code, 0) << fused.err;
  CliRun mono = Movedepth(common + " --set network.depth_output=mono --out " + (tmp / "mono"), tmp);
  ASSERT_EQ(mono.code, 0) << mono.err;
  const nlohmann::json f = ReadJsonFile(tmp / "fused/summary.json"), m = ReadJsonFile(tmp / "mono/summary.json");
  EXPECT_EQ(f["depth_output"], "fused");
  EXPECT_EQ(m["depth_output"], "mono");
  auto df = ReadDepthPng(tmp / "fused/depth/000004.png"), dm = ReadDepthPng(tmp / "mono/depth/000004.png");
  ASSERT_TRUE(df.ok() && dm.ok());
  EXPECT_GT(cv::norm(*df, *dm, cv::NORM_L1) / df->total(), 0.01);  // metres per pixel
  EXPECT_NE(f["map_points"], m["map_points"]);  // the map is built from the depth written
  CliRun bad = Movedepth(common + " --set network.depth_output=mvs --out " + (tmp / "bad"), tmp);
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("network.depth_output"), std::string::npos) << bad.err;
}

// depth_calibration: the written depth is the uncorrected run's through the curve summary.json
// reports (fitted to the tracks); too few points leave it untouched with a note; without geometry
// the setting is an error naming both keys.
TEST(Cli, DepthCalibrationRewritesTheDepthThroughItsCurve) {
  TempDir tmp;
  const std::string common = ShippedSampleReconstruct(12);
  const std::string on = " --set depth_calibration.enabled=true --set depth_calibration.min_points=100"
                         " --set depth_calibration.points_per_bin=40";
  CliRun plain = Movedepth(common + " --set depth_calibration.enabled=false --out " + (tmp / "plain"), tmp);
  ASSERT_EQ(plain.code, 0) << plain.err;
  CliRun cal = Movedepth(common + on + " --set depth_calibration.local_lambda=0 --set depth_calibration.curve=true --out " +
                             (tmp / "cal"), tmp);
  ASSERT_EQ(cal.code, 0) << cal.err;
  const nlohmann::json p = ReadJsonFile(tmp / "plain/summary.json"), c = ReadJsonFile(tmp / "cal/summary.json");
  EXPECT_TRUE(p["depth_calibration"].is_null());
  const nlohmann::json& dc = c["depth_calibration"];
  ASSERT_TRUE(dc["applied"].get<bool>()) << dc.dump();
  EXPECT_GE(dc["points"].get<int>(), 100);
  DepthCalibration curve;
  for (const nlohmann::json& k : dc["knots"]) {
    curve.knot_depth_m.push_back(k["depth_m"].get<double>());
    curve.knot_factor.push_back(k["factor"].get<double>());
  }
  ASSERT_GE(curve.knot_depth_m.size(), 2u);
  auto depth_of = [&](const std::string& run, int f) {
    char name[32];
    std::snprintf(name, sizeof(name), "/depth/%06d.png", f);
    return ReadDepthPng(tmp / run + name);
  };
  double changed = 0;
  for (int f : {3, 8}) {
    auto dp = depth_of("plain", f), dcal = depth_of("cal", f);
    ASSERT_TRUE(dp.ok() && dcal.ok());
    cv::Mat expected = dp->clone();
    curve.ApplyInPlace(expected);
    // The PNGs keep 1/256 m: the calibrated one is rounded once more.
    EXPECT_LE(cv::norm(expected, *dcal, cv::NORM_INF), 0.6 / 256) << f;
    changed += cv::norm(*dp, *dcal, cv::NORM_L1) / dp->total();
  }
  EXPECT_GT(changed, 0.001);  // metres per pixel: the curve is not the identity
  CliRun few = Movedepth(common + " --set depth_calibration.enabled=true --set depth_calibration.curve=true"
                                  " --set depth_calibration.local_lambda=0 --set depth_calibration.min_points=100000 --out " +
                             (tmp / "few"), tmp);
  ASSERT_EQ(few.code, 0) << few.err;
  const nlohmann::json fj = ReadJsonFile(tmp / "few/summary.json")["depth_calibration"];
  EXPECT_FALSE(fj["applied"].get<bool>());
  EXPECT_NE(fj["note"].get<std::string>().find("min_points"), std::string::npos) << fj.dump();
  auto d_plain = depth_of("plain", 8), d_few = depth_of("few", 8);
  ASSERT_TRUE(d_plain.ok() && d_few.ok());
  EXPECT_EQ(cv::norm(*d_plain, *d_few, cv::NORM_INF), 0.0);
  CliRun bad = Movedepth(common + " --set depth_calibration.enabled=true --set geometry.enabled=false --out " +
                             (tmp / "bad"), tmp);
  ASSERT_EQ(bad.code, 0) << bad.err;  // skipped, and the summary says why
  const nlohmann::json bj = ReadJsonFile(tmp / "bad/summary.json")["depth_calibration"];
  EXPECT_FALSE(bj["applied"].get<bool>()) << bj.dump();
  EXPECT_NE(bj["note"].get<std::string>().find("geometry.enabled"), std::string::npos) << bj.dump();

  // The local correction alone: each frame moved by its own points, within the bound, no curve.
  CliRun local = Movedepth(common + " --set depth_calibration.enabled=true --set depth_calibration.curve=false"
                                    " --set depth_calibration.local_lambda=1000 --set depth_calibration.min_points=100000"
                                    " --set depth_calibration.flow=false --out " + (tmp / "local"), tmp);
  ASSERT_EQ(local.code, 0) << local.err;
  const nlohmann::json lj = ReadJsonFile(tmp / "local/summary.json")["depth_calibration"];
  EXPECT_FALSE(lj["curve_applied"].get<bool>()) << lj.dump();
  EXPECT_TRUE(lj["applied"].get<bool>()) << lj.dump();
  ASSERT_TRUE(lj["local"].is_object()) << lj.dump();
  // keep_scale: the ratios are divided by the video's median, also with fewer points than a curve needs.
  EXPECT_NE(lj["note"].get<std::string>().find("curve off"), std::string::npos) << lj.dump();
  EXPECT_DOUBLE_EQ(lj["local"]["scale_divided"].get<double>(), lj["median_factor"].get<double>());
  EXPECT_NE(lj["median_factor"].get<double>(), 1.0);
  EXPECT_GT(lj["local"]["points"].get<int>(), 100) << lj.dump();
  EXPECT_GT(lj["local"]["changed_over_5_percent_share"].get<double>(), 0.0) << lj.dump();
  double moved = 0;
  for (int f : {3, 8}) {
    auto dp = depth_of("plain", f), dl = depth_of("local", f);
    ASSERT_TRUE(dp.ok() && dl.ok());
    cv::Mat ratio;
    cv::divide(*dl, cv::max(*dp, 1e-3), ratio);
    double lo = 0, hi = 0;
    cv::minMaxLoc(ratio, &lo, &hi, nullptr, nullptr, *dp > 0.5);
    EXPECT_GE(lo, std::exp(-0.5) - 0.01) << f;  // max_correction 0.5
    EXPECT_LE(hi, std::exp(0.5) + 0.01) << f;
    moved += cv::norm(*dp, *dl, cv::NORM_L1) / dp->total();
  }
  EXPECT_GT(moved, 0.001);
  // Flow points join the tracks: many more points, the depth moves again, within the same bound.
  CliRun flow = Movedepth(common + " --set depth_calibration.enabled=true --set depth_calibration.curve=false"
                                   " --set depth_calibration.local_lambda=1000 --set depth_calibration.min_points=100000"
                                   " --set depth_calibration.flow=true --out " + (tmp / "flow"), tmp);
  ASSERT_EQ(flow.code, 0) << flow.err;
  const nlohmann::json fl = ReadJsonFile(tmp / "flow/summary.json")["depth_calibration"]["local"];
  ASSERT_TRUE(fl["flow"].is_object()) << fl.dump();
  EXPECT_GE(fl["flow"]["frames"].get<int>(), 8) << fl.dump();  // of 12 (the first frames barely move)
  EXPECT_GT(fl["flow"]["points"].get<int>(), lj["local"]["points"].get<int>()) << fl.dump();
  // The flow points not dropped as too far from the depth are used, beside the tracks'.
  EXPECT_EQ(fl["points"].get<int>(), lj["local"]["points"].get<int>() + fl["flow"]["points"].get<int>() -
                                         fl["flow"]["dropped_far_from_depth"].get<int>())
      << fl.dump();
  EXPECT_DOUBLE_EQ(fl["scale_divided"].get<double>(), lj["local"]["scale_divided"].get<double>());  // tracks' median
  double flow_moved = 0;
  for (int f : {3, 8}) {
    auto dl = depth_of("local", f), dfl = depth_of("flow", f), dp = depth_of("plain", f);
    ASSERT_TRUE(dl.ok() && dfl.ok() && dp.ok());
    cv::Mat ratio;
    cv::divide(*dfl, cv::max(*dp, 1e-3), ratio);
    double lo = 0, hi = 0;
    cv::minMaxLoc(ratio, &lo, &hi, nullptr, nullptr, *dp > 0.5);
    EXPECT_GE(lo, std::exp(-0.5) - 0.01) << f;
    EXPECT_LE(hi, std::exp(0.5) + 0.01) << f;
    flow_moved += cv::norm(*dl, *dfl, cv::NORM_L1) / dl->total();
  }
  EXPECT_GT(flow_moved, 0.001);
  // The default adds the gaps 2 and 3 to gap 1: one gap alone gives fewer points.
  EXPECT_EQ(fl["flow"]["max_gap"].get<int>(), 3) << fl.dump();
  CliRun one_gap = Movedepth(common + " --set depth_calibration.flow=true --set depth_calibration.flow_max_gap=1 --out " +
                                 (tmp / "one_gap"), tmp);
  ASSERT_EQ(one_gap.code, 0) << one_gap.err;
  const nlohmann::json og = ReadJsonFile(tmp / "one_gap/summary.json")["depth_calibration"]["local"]["flow"];
  EXPECT_EQ(og["max_gap"].get<int>(), 1) << og.dump();
  EXPECT_GT(og["points"].get<int>(), 0) << og.dump();
  EXPECT_LT(og["points"].get<int>(), fl["flow"]["points"].get<int>()) << og.dump();
  // A tighter bound against the depth drops more of the same points.
  CliRun tight = Movedepth(common + " --set depth_calibration.flow=true"
                                    " --set depth_calibration.flow_max_log_ratio_to_depth=0.05 --out " + (tmp / "tight"), tmp);
  ASSERT_EQ(tight.code, 0) << tight.err;
  const nlohmann::json tj = ReadJsonFile(tmp / "tight/summary.json")["depth_calibration"]["local"]["flow"];
  EXPECT_EQ(tj["points"].get<int>(), fl["flow"]["points"].get<int>()) << tj.dump();
  EXPECT_GT(tj["dropped_far_from_depth"].get<int>(), fl["flow"]["dropped_far_from_depth"].get<int>()) << tj.dump();
  // Without the local correction the flow points have nowhere to go: the run says so in its log.
  CliRun flow_alone = Movedepth(common + " --set depth_calibration.curve=true --set depth_calibration.local_lambda=0"
                                         " --set depth_calibration.flow=true --out " + (tmp / "flow_alone"), tmp);
  ASSERT_EQ(flow_alone.code, 0) << flow_alone.err;
  EXPECT_TRUE(ReadJsonFile(tmp / "flow_alone/summary.json")["depth_calibration"]["local"].is_null());
  const Result<std::string> flow_log = ReadFileBytes(tmp / "flow_alone/run.log");
  ASSERT_TRUE(flow_log.ok());
  EXPECT_NE(flow_log->find("depth_calibration.flow needs the local correction"), std::string::npos);
  CliRun nothing = Movedepth(common + " --set depth_calibration.enabled=true --set depth_calibration.curve=false"
                                      " --set depth_calibration.local_lambda=0 --out " + (tmp / "nothing"), tmp);
  EXPECT_NE(nothing.code, 0);
  EXPECT_NE(nothing.err.find("depth_calibration.curve"), std::string::npos) << nothing.err;
}

// The README's main job on the committed sample (the stages this build has).
TEST(Cli, ReconstructsTheSample) {
  TempDir tmp;
  const std::string sample = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  // A random tiny model's depth does not agree from frame to frame, so the consistency check
  // would leave no map to write: it is off here (its own test uses the shipped model).
  CliRun r = Movedepth("reconstruct --no-progress --input " + sample + " --model " + TinyModel(tmp) +
                           " --set mapping.consistency_window=0 --out " + (tmp / "out"), tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream in(tmp / "out/summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 36);
  EXPECT_EQ(s["input"]["kind"], "kitti_raw");
  EXPECT_EQ(s["scale_source"], "speed");
  EXPECT_GE(s["static_frames"].get<int>(), 5);  // the sample stands still for about a second
  ASSERT_TRUE(s["trajectory_error"].is_object());
  std::printf("sample (tiny random model): ATE %.3f m without alignment, %.3f m SE3\n",
              s["trajectory_error"]["ate_rmse_m_no_alignment"].get<double>(),
              s["trajectory_error"]["ate_rmse_m_se3"].get<double>());
  // Every artefact exists and reads back.
  auto traj = ReadKittiTrajectory(tmp / "out/trajectory_kitti.txt");
  ASSERT_TRUE(traj.ok());
  EXPECT_EQ(traj->size(), 36u);
  auto tum = ReadTumTrajectory(tmp / "out/trajectory_tum.txt");
  ASSERT_TRUE(tum.ok());
  EXPECT_EQ(tum->size(), 36u);
  auto depth = ReadDepthPng(tmp / "out/depth/000035.png");
  ASSERT_TRUE(depth.ok());
  EXPECT_EQ(depth->cols, 640);
  EXPECT_TRUE(std::filesystem::exists(tmp / "out/uncertainty/000035.png"));
  auto map = ReadPly(tmp / "out/map.ply");
  ASSERT_TRUE(map.ok());
  EXPECT_GT(map->size(), 1000u);
  EXPECT_TRUE(ReadPcd(tmp / "out/map.pcd").ok());
  for (const char* v : {"videos/depth.mp4", "videos/map_flythrough.mp4"}) {
    cv::VideoCapture cap(tmp / ("out/" + std::string(v)));
    ASSERT_TRUE(cap.isOpened()) << v;
    cv::Mat frame;
    EXPECT_TRUE(cap.read(frame)) << v;
    EXPECT_FALSE(frame.empty());
  }
  for (const char* f : {"run.log", "config_effective.yaml"}) EXPECT_TRUE(std::filesystem::exists(tmp / ("out/" + std::string(f))));
  // Per-frame velocity, scale and static flags: a header and 36 rows; the sample stands still for
  // a while, flagged in the `static` column.
  std::ifstream fcsv(tmp / "out/frames.csv");
  int rows = 0, statics = 0;
  for (std::string l; std::getline(fcsv, l);) {
    if (l.empty() || l[0] == '#' || l.rfind("frame,", 0) == 0) continue;
    ++rows;
    std::vector<std::string> cols;
    std::stringstream ls(l);
    for (std::string c; std::getline(ls, c, ',');) cols.push_back(c);
    ASSERT_GE(cols.size(), 13u) << l;  // pose_note may be empty (then 13 fields)
    EXPECT_TRUE(cols[10] == "speed" || cols[10] == "camera_height" || cols[10] == "running" || cols[10] == "fallback")
        << "scale_source: " << l;
    EXPECT_FALSE(cols[3].empty()) << "the sample has OXTS speeds: " << l;
    statics += cols[7] == "1";
  }
  EXPECT_EQ(rows, 36);
  EXPECT_EQ(statics, s["static_frames"].get<int>());
  // The pose graph got skip edges (t-2, t) while the car moves.
  EXPECT_GT(s["pose_graph"]["skip_edges"].get<int>(), 10);

  // export: crop + voxel grid to PCD, the trajectory to KITTI.
  CliRun ex = Movedepth("export " + (tmp / "out") + " --cloud " + (tmp / "x/small.pcd") +
                            " --voxel 0.5 --crop -20 -10 0 20 10 30 --trajectory " + (tmp / "x/t.txt") +
                            " --trajectory-format kitti", tmp);
  ASSERT_EQ(ex.code, 0) << ex.err;
  auto small = ReadPcd(tmp / "x/small.pcd");
  ASSERT_TRUE(small.ok()) << small.status().message();
  EXPECT_GT(small->size(), 10u);
  EXPECT_LT(small->size(), map->size());
  for (const MapPoint& p : *small) {
    EXPECT_GE(p.position.z(), 0.0f);
    EXPECT_LE(p.position.z(), 30.0f);
  }
  auto t2 = ReadKittiTrajectory(tmp / "x/t.txt");
  ASSERT_TRUE(t2.ok());
  ASSERT_EQ(t2->size(), 36u);
  EXPECT_TRUE((*t2)[35].isApprox((*traj)[35], 1e-9));
  EXPECT_NE(Movedepth("export " + (tmp / "out") + " --cloud " + (tmp / "x/small.pcd"), tmp).code, 0);  // exists
  CliRun badcrop = Movedepth("export " + (tmp / "out") + " --cloud " + (tmp / "x/c.ply") + " --crop 1 1 1 0 0 0", tmp);
  EXPECT_NE(badcrop.code, 0);
  EXPECT_NE(badcrop.err.find("minimum must be <="), std::string::npos) << badcrop.err;
  // Silently accepted before: a crop that keeps nothing, a NaN voxel, an MP4 named .avi.
  CliRun empty = Movedepth("export " + (tmp / "out") + " --cloud " + (tmp / "x/e.ply") + " --crop 1000 1000 1000 1001 1001 1001", tmp);
  EXPECT_NE(empty.code, 0);
  EXPECT_NE(empty.err.find("keeps none of the"), std::string::npos) << empty.err;
  EXPECT_FALSE(std::filesystem::exists(tmp / "x/e.ply"));
  CliRun nanvox = Movedepth("export " + (tmp / "out") + " --cloud " + (tmp / "x/n.ply") + " --voxel nan", tmp);
  EXPECT_NE(nanvox.code, 0);
  EXPECT_NE(nanvox.err.find("--voxel must be a number"), std::string::npos) << nanvox.err;
  CliRun avi = Movedepth("render " + (tmp / "out") + " --no-progress --out " + (tmp / "x/v.avi"), tmp);
  EXPECT_NE(avi.code, 0);
  EXPECT_NE(avi.err.find("must end in .mp4"), std::string::npos) << avi.err;

  // render: bird's-eye PNG frames coloured by height, a frame range, a small size.
  CliRun bev = Movedepth("render " + (tmp / "out") + " --no-progress --camera birdseye --color height --width 160 "
                             "--height 96 --format png --first 2 --last 5 --out " + (tmp / "bev"), tmp);
  ASSERT_EQ(bev.code, 0) << bev.err;
  for (int f = 0; f < 4; ++f) {
    char name[32];
    std::snprintf(name, sizeof(name), "bev/%06d.png", f);
    const cv::Mat img = cv::imread(tmp / name);
    ASSERT_FALSE(img.empty()) << name;
    EXPECT_EQ(img.size(), cv::Size(160, 96));
    EXPECT_GT(cv::countNonZero(img.reshape(1) != 30), 100) << "only background in " << name;
  }
  EXPECT_FALSE(std::filesystem::exists(tmp / "bev/000004.png"));
  // The same view in RGB differs from the height colouring over many pixels (the map is drawn).
  CliRun rgb = Movedepth("render " + (tmp / "out") + " --no-progress --camera birdseye --color rgb --width 160 "
                             "--height 96 --format png --first 2 --last 2 --out " + (tmp / "bev_rgb"), tmp);
  ASSERT_EQ(rgb.code, 0) << rgb.err;
  cv::Mat diff;
  cv::absdiff(cv::imread(tmp / "bev/000000.png"), cv::imread(tmp / "bev_rgb/000000.png"), diff);
  EXPECT_GT(cv::countNonZero(diff.reshape(1) > 20), 500);
  // Orbit coloured by depth and the depth video at another height, as MP4s.
  CliRun orbit = Movedepth("render " + (tmp / "out") + " --no-progress --camera orbit --color depth --width 128 "
                               "--height 96 --last 9", tmp);
  ASSERT_EQ(orbit.code, 0) << orbit.err;
  CliRun dv = Movedepth("render " + (tmp / "out") + " --no-progress --video depth --height 96 --last 4", tmp);
  ASSERT_EQ(dv.code, 0) << dv.err;
  for (const char* v : {"videos/map_orbit_depth.mp4", "videos/depth_h96.mp4"}) {
    cv::VideoCapture cap(tmp / ("out/" + std::string(v)));
    ASSERT_TRUE(cap.isOpened()) << v;
    EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT)), std::string(v).find("orbit") != std::string::npos ? 10 : 5) << v;
  }
  CliRun badcam = Movedepth("render " + (tmp / "out") + " --camera drone", tmp);
  EXPECT_NE(badcam.code, 0);
  EXPECT_EQ(CountLines(badcam.err), 1) << badcam.err;
  EXPECT_NE(badcam.err.find("'drone' is not one of follow, birdseye, orbit"), std::string::npos) << badcam.err;
  CliRun notdir = Movedepth("render " + (tmp / "x"), tmp);
  EXPECT_NE(notdir.code, 0);
  EXPECT_NE(notdir.err.find("summary.json: not found"), std::string::npos) << notdir.err;
}

// eval-traj on files with a known error: a 2% scale drift on a straight 300 m drive.
TEST(Cli, EvalTrajReportsKnownDrift) {
  TempDir tmp;
  std::vector<Pose3> gt, est;
  std::vector<TimedPose> gt_tum, est_tum;
  for (int i = 0; i < 301; ++i) {
    Pose3 g = Pose3::Identity();
    g.translation() = Eigen::Vector3d(0, 0, 1.0 * i);
    Pose3 e = g;
    e.translation() *= 1.02;
    gt.push_back(g);
    est.push_back(e);
    gt_tum.push_back({1000.0 + 0.1 * i, g});
    est_tum.push_back({1000.003 + 0.1 * i, e});
  }
  ASSERT_TRUE(WriteKittiTrajectory(tmp / "gt.txt", gt).ok());
  ASSERT_TRUE(WriteKittiTrajectory(tmp / "est.txt", est).ok());
  ASSERT_TRUE(WriteTumTrajectory(tmp / "gt.tum", gt_tum).ok());
  ASSERT_TRUE(WriteTumTrajectory(tmp / "est.tum", est_tum).ok());
  for (const std::string ext : {"txt", "tum"}) {
    CliRun r = Movedepth("eval-traj --est " + (tmp / ("est." + ext)) + " --gt " + (tmp / ("gt." + ext)) +
                             " --out " + (tmp / "r.json"), tmp);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("KITTI segments 100..800 m"), std::string::npos) << r.out;
    std::ifstream in(tmp / "r.json");
    const nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_EQ(j["matched_poses"], 301);
    EXPECT_EQ(j["matching"].get<std::string>().rfind(ext == "tum" ? "timestamps" : "index", 0), 0u);
    // Segments end one frame (1 m) past their length: t_err = 2% x (L + 1) / L.
    const auto& per = j["kitti_segments"]["per_length"];
    EXPECT_NEAR(per[0]["t_err_pct"].get<double>(), 2.0 * 101 / 100, 1e-6);
    EXPECT_NEAR(per[1]["t_err_pct"].get<double>(), 2.0 * 201 / 200, 1e-6);
    EXPECT_EQ(per[2]["segments"], 0);  // 300 m segments need more than 300 m of path
    EXPECT_NEAR(j["short_segments"]["per_length"][0]["t_err_pct"].get<double>(), 2.0 * 11 / 10, 1e-6);
    EXPECT_NEAR(j["ate"]["sim3"]["scale"].get<double>(), 1 / 1.02, 1e-9);
    EXPECT_NEAR(j["rpe"]["1_frames"]["translation_m"]["rmse"].get<double>(), 0.02, 1e-9);
  }
  // The bird's-eye plot: ground truth (black) and the estimate and a comparison drawn.
  CliRun p = Movedepth("eval-traj --est " + (tmp / "est.txt") + " --gt " + (tmp / "gt.txt") + " --compare " +
                           (tmp / "gt.txt") + " --plot " + (tmp / "plot.png"), tmp);
  ASSERT_EQ(p.code, 0) << p.err;
  const cv::Mat plot = cv::imread(tmp / "plot.png");
  ASSERT_EQ(plot.size(), cv::Size(800, 800));
  cv::Mat reddish;
  cv::inRange(plot, cv::Scalar(0, 0, 150), cv::Scalar(120, 120, 255), reddish);
  EXPECT_GT(cv::countNonZero(reddish), 200) << "the estimate's line is drawn";
  // With --correct-scale the drift is gone.
  CliRun c = Movedepth("eval-traj --correct-scale --est " + (tmp / "est.txt") + " --gt " + (tmp / "gt.txt") +
                           " --out " + (tmp / "c.json"), tmp);
  ASSERT_EQ(c.code, 0) << c.err;
  std::ifstream in(tmp / "c.json");
  EXPECT_LT(nlohmann::json::parse(in)["kitti_segments"]["t_err_pct"].get<double>(), 1e-6);
  // Bad input: 11 numbers, NaN, time going back, an empty file, mismatched counts.
  WriteText(tmp / "bad11.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n");
  WriteText(tmp / "nan.txt", "1 0 0 nan 0 1 0 0 0 0 1 0\n");
  WriteText(tmp / "back.tum", "2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n");
  WriteText(tmp / "empty.txt", "");
  struct Case {
    std::string est, expect;
  } cases[] = {{"bad11.txt", "bad11.txt:2: 11 numbers"},
               {"nan.txt", "nan.txt:1:"},
               {"back.tum", "back.tum:2: timestamps must increase"},
               {"empty.txt", "empty.txt: no poses"},
               {"missing.txt", "missing.txt"}};
  for (const Case& k : cases) {
    CliRun r = Movedepth("eval-traj --est " + (tmp / k.est) + " --gt " + (tmp / "gt.txt"), tmp);
    EXPECT_NE(r.code, 0) << k.est;
    EXPECT_EQ(CountLines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(k.expect), std::string::npos) << r.err;
  }
  ASSERT_TRUE(WriteKittiTrajectory(tmp / "short.txt", std::vector<Pose3>(est.begin(), est.begin() + 100)).ok());
  CliRun m = Movedepth("eval-traj --est " + (tmp / "short.txt") + " --gt " + (tmp / "gt.txt"), tmp);
  EXPECT_NE(m.code, 0);
  EXPECT_NE(m.err.find("correspond by index"), std::string::npos) << m.err;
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


// groundtruth --lidar-heading on the real drive, on its first 4 scan pairs (frames 0-30). The
// LiDAR's direction of travel is compared with the OXTS poses'; the corrected trajectory keeps
// the OXTS positions' distances and heading changes and turns the direction of travel by the
// reported yaw. On this drive the LiDAR sees the travel about 0.5 deg left of what the OXTS poses
// say (all pairs: -0.55 deg; README): a loose regression guard for that finding (these 4 pairs
// include frames 10-30, where the OXTS track also swings sideways).
TEST(Cli, LidarHeadingCheckOnRealDrive) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  TempDir tmp;
  CliRun r = Movedepth("groundtruth --input " + testing::KittiDriveDir() + " --out " + (tmp / "gt") +
                           " --lidar-heading --lidar-max-pairs 4 --threads 2",
                       tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("LiDAR vs OXTS, 4 scan pairs"), std::string::npos) << r.out;
  const nlohmann::json j = ReadJsonFile(tmp / "gt/groundtruth.json")["lidar_heading"];
  ASSERT_EQ(j["pairs"].size(), 4u);
  EXPECT_EQ(j["pairs"][3]["frames"], nlohmann::json({20, 30}));
  EXPECT_EQ(j["pairs_used"], 4);
  for (const auto& p : j["pairs"]) {
    EXPECT_TRUE(p["converged"].get<bool>());
    EXPECT_GT(p["inlier_fraction"].get<double>(), 0.4);
    EXPECT_NEAR(p["lidar"]["length_m"].get<double>() / p["oxts"]["length_m"].get<double>(), 1.0, 0.03);
    EXPECT_NEAR(p["lidar"]["heading_change_deg"].get<double>(), p["oxts"]["heading_change_deg"].get<double>(), 0.2);
  }
  const double yaw = j["yaw_correction_deg"].get<double>();
  EXPECT_LT(yaw, -0.2);
  EXPECT_GT(yaw, -1.0);
  auto oxts = ReadKittiTrajectory(tmp / "gt/gt_trajectory_kitti.txt");
  auto fixed = ReadKittiTrajectory(tmp / "gt/gt_trajectory_kitti_lidar_heading.txt");
  ASSERT_TRUE(oxts.ok() && fixed.ok());
  ASSERT_EQ(fixed->size(), 144u);
  EXPECT_TRUE((*fixed)[0].isApprox(Pose3::Identity(), 1e-6));  // the OXTS file: identity to ~1e-7
  const int last = 143;
  EXPECT_NEAR((*fixed)[last].translation().norm(), (*oxts)[last].translation().norm(), 1e-6);
  const Eigen::Vector3d a = ((*oxts)[4].inverse() * (*oxts)[5]).translation();
  const Eigen::Vector3d b = ((*fixed)[4].inverse() * (*fixed)[5]).translation();
  EXPECT_NEAR(std::atan2(b.x(), b.z()) - std::atan2(a.x(), a.z()), yaw * M_PI / 180, 1e-6);
  // On a synthetic drive (no velodyne scans) the check is refused with the reason.
  CliRun syn = Movedepth("groundtruth --input " + std::string(MOVEDEPTH_SOURCE_DIR) +
                             "/data_samples/sample_drive/synth_sync --out " + (tmp / "sgt") + " --lidar-heading",
                         tmp);
  EXPECT_NE(syn.code, 0);
  EXPECT_NE(syn.err.find("--lidar-heading needs at least 4 frames with velodyne scans"), std::string::npos) << syn.err;
}


// The drive's ground-truth world_from_cam of `indices`, in the world of the first of them.
std::vector<Pose3> GroundTruthTrajectory(const KittiRawSource& src, const std::vector<int>& indices) {
  const Pose3 world0_from_gt = src.GroundTruthWorldFromCam(indices.front())->inverse();
  std::vector<Pose3> trajectory;
  for (int idx : indices) trajectory.push_back(world0_from_gt * *src.GroundTruthWorldFromCam(idx));
  return trajectory;
}

// A reconstruct output folder with only what eval-map reads: `map` moved by `shift`, the
// trajectory and a summary naming `input` and its frames.
void WriteMapOnlyRun(const std::string& dir, const std::vector<MapPoint>& map, const Eigen::Vector3f& shift,
                     const std::vector<Pose3>& trajectory, const std::vector<int>& indices, const std::string& input) {
  std::filesystem::create_directories(dir);
  std::vector<MapPoint> moved = map;
  for (MapPoint& m : moved) m.position += shift;
  ASSERT_TRUE(WritePly(dir + "/map.ply", moved).ok());
  ASSERT_TRUE(WriteKittiTrajectory(dir + "/trajectory_kitti.txt", trajectory).ok());
  const nlohmann::json summary = {
      {"source_indices", indices}, {"fps", 10.0}, {"input", {{"path", input}, {"kind", "kitti_raw"}, {"camera", 2}}}};
  WriteText(dir + "/summary.json", summary.dump());
}

// Runs eval-map on `dir` against `input`; its table must contain `expect`. Returns the JSON report.
nlohmann::json EvalMapReport(const std::string& dir, const std::string& input, const std::string& expect,
                             const TempDir& tmp) {
  CliRun r = Movedepth("eval-map " + dir + " --input " + input + " --threads 2 --out " + dir + "/map_eval.json", tmp);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find(expect), std::string::npos) << r.out;
  return ReadJsonFile(dir + "/map_eval.json");
}

// eval-map end to end on the real drive: a "map" made of the drive's own LiDAR points (placed by
// the OXTS poses, the trajectory the OXTS one) lies on the reference; the same map moved 1 m down
// does not, and the SE(3) alignment cannot undo it (the trajectory is already exact).
TEST(Cli, EvalMapScoresAMapAgainstTheLidar) {
  MOVEDEPTH_REQUIRE_SHARED_DATA();
  TempDir tmp;
  auto src = KittiRawSource::Open(testing::KittiDriveDir(), 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  const std::vector<int> indices = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10};  // scans 0, 5 and 10 exist
  const Pose3 cam_from_velo = (*src)->calibration().RectFromVelo(2);
  const Intrinsics k = (*src)->intrinsics();
  const std::vector<Pose3> trajectory = GroundTruthTrajectory(**src, indices);
  std::vector<MapPoint> map;
  for (int idx : indices) {
    const Pose3& world_from_cam = trajectory[idx];
    if (idx % 10) continue;  // scans 0 and 10 make the map; 0, 5 and 10 are the reference
    auto scan = ReadVelodyneScan((*src)->VelodynePath(idx));
    ASSERT_TRUE(scan.ok()) << scan.status().message();
    for (const Eigen::Vector4f& p : *scan) {
      const Eigen::Vector3d x = cam_from_velo * p.head<3>().cast<double>();
      if (!(x.z() > 1) || x.z() > 30) continue;
      const Eigen::Vector2d uv = k.Project(x);
      if (uv.x() < 0 || uv.y() < 0 || uv.x() > k.width - 1 || uv.y() > k.height - 1) continue;
      MapPoint m;
      m.position = (world_from_cam * x).cast<float>();
      map.push_back(m);
    }
  }
  ASSERT_GT(map.size(), 20000u);
  const std::string drive = testing::KittiDriveDir();
  auto write_run = [&](const std::string& dir, const Eigen::Vector3f& shift) {
    WriteMapOnlyRun(dir, map, shift, trajectory, indices, drive);
  };
  auto score = [&](const std::string& dir) { return EvalMapReport(dir, drive, "LiDAR-covered map points", tmp); };
  write_run(tmp / "exact", Eigen::Vector3f::Zero());
  write_run(tmp / "moved", Eigen::Vector3f(0.0f, 1.0f, 0.0f));  // 1 m down (camera y), off the road
  const nlohmann::json exact = score(tmp / "exact"), moved = score(tmp / "moved");
  EXPECT_EQ(exact["scans"], 3);
  EXPECT_EQ(exact["no_alignment"]["map_points_in_set"], map.size());
  // Every map point is a LiDAR point of a scan the reference holds (thinned to 5 cm voxels).
  EXPECT_LT(exact["no_alignment"]["median_m"].get<double>(), 0.05) << exact.dump(2);
  EXPECT_GT(exact["no_alignment"]["precision_within_0.20_m"].get<double>(), 0.95);
  EXPECT_LT(exact["se3_aligned"]["median_m"].get<double>(), 0.05);
  EXPECT_GT(exact["lidar_covered_no_alignment"]["map_points_in_set"].get<double>(), 0.9 * map.size());
  EXPECT_LE(exact["lidar_covered_no_alignment"]["map_points_in_set"].get<size_t>(), map.size());
  // 1 m down: most points (the road's) are far from the surfaces they came from.
  EXPECT_GT(moved["no_alignment"]["median_m"].get<double>(), 0.3) << moved.dump(2);
  EXPECT_LT(moved["no_alignment"]["precision_within_0.20_m"].get<double>(), 0.5);
  EXPECT_GT(moved["se3_aligned"]["median_m"].get<double>(), 0.3);
  // Completeness: the map covers the reference where it is exact.
  EXPECT_GT(exact["no_alignment"]["completeness_within_0.50_m"].get<double>(),
            moved["no_alignment"]["completeness_within_0.20_m"].get<double>());
  // --gt-poses: the drive's own poses from a file score the same, the same poses with every camera
  // turned by 3 deg of yaw do not; a file with another number of poses than the drive has frames
  // is refused, naming it.
  std::vector<Pose3> all, turned;
  const Pose3 yaw_turn(Eigen::AngleAxisd(3 * M_PI / 180, Eigen::Vector3d::UnitY()));
  for (int i = 0; i < (*src)->NumFrames(); ++i) {
    all.push_back(*(*src)->GroundTruthWorldFromCam(i));
    turned.push_back(yaw_turn * all.back() * yaw_turn.inverse());
  }
  ASSERT_TRUE(WriteKittiTrajectory(tmp / "gt_all.txt", all).ok());
  ASSERT_TRUE(WriteKittiTrajectory(tmp / "gt_turned.txt", turned).ok());
  CliRun turned_run = Movedepth("eval-map " + (tmp / "exact") + " --input " + drive + " --threads 2 --gt-poses " +
                                    (tmp / "gt_turned.txt") + " --out " + (tmp / "turned.json"),
                                tmp);
  ASSERT_EQ(turned_run.code, 0) << turned_run.err;
  EXPECT_GT(ReadJsonFile(tmp / "turned.json")["no_alignment"]["median_m"].get<double>(),
            exact["no_alignment"]["median_m"].get<double>() + 0.01);  // 0.022 m; the same poses: 0
  ASSERT_TRUE(WriteKittiTrajectory(tmp / "gt_short.txt", trajectory).ok());
  CliRun given = Movedepth("eval-map " + (tmp / "exact") + " --input " + drive + " --threads 2 --gt-poses " +
                               (tmp / "gt_all.txt") + " --out " + (tmp / "given.json"),
                           tmp);
  ASSERT_EQ(given.code, 0) << given.err;
  const nlohmann::json g = ReadJsonFile(tmp / "given.json");
  // Up to the precision of the pose file.
  EXPECT_NEAR(g["no_alignment"]["median_m"].get<double>(), exact["no_alignment"]["median_m"].get<double>(), 1e-4);
  EXPECT_EQ(g["gt_poses"], tmp / "gt_all.txt");
  CliRun short_file = Movedepth("eval-map " + (tmp / "exact") + " --input " + drive + " --gt-poses " +
                                    (tmp / "gt_short.txt"),
                                tmp);
  EXPECT_NE(short_file.code, 0);
  EXPECT_NE(short_file.err.find("gt_short.txt: 11 poses but"), std::string::npos) << short_file.err;
}

// eval-map on a synthetic drive: the reference is the drive's exact dense depth. A "map" made of
// that depth (frames the reference does not use, placed by the true poses) lies on it; the same
// map 1 m down does not.
TEST(Cli, EvalMapScoresASyntheticDriveAgainstItsDenseDepth) {
  TempDir tmp;
  const std::string sample = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  auto src = KittiRawSource::Open(sample, 2);
  ASSERT_TRUE(src.ok()) << src.status().message();
  std::vector<int> indices;
  for (int i = 0; i <= 20; ++i) indices.push_back(i);
  const Intrinsics k = (*src)->intrinsics();
  const std::vector<Pose3> trajectory = GroundTruthTrajectory(**src, indices);
  std::vector<MapPoint> map;
  for (int idx : indices) {
    const Pose3& world_from_cam = trajectory[idx];
    if (idx % 5 != 2) continue;  // frames 2, 7, 12, 17 make the map; 0, 5, 10, 15, 20 are the reference
    auto depth = ReadDepthPng(synth_layout::DenseDepthPath(sample, idx));
    ASSERT_TRUE(depth.ok()) << depth.status().message();
    auto moving = synth_layout::ReadMovingMask(sample, idx);
    ASSERT_TRUE(moving.ok()) << moving.status().message();
    for (int y = 0; y < depth->rows; y += 2) {
      for (int x = 0; x < depth->cols; x += 2) {
        const float z = depth->at<float>(y, x);
        if (!(z > 1 && z < 30) || (!moving->empty() && moving->at<uint8_t>(y, x))) continue;
        MapPoint m;
        m.position = (world_from_cam * k.Unproject(x, y, z)).cast<float>();
        map.push_back(m);
      }
    }
  }
  ASSERT_GT(map.size(), 10000u);
  auto write_run = [&](const std::string& dir, const Eigen::Vector3f& shift) {
    WriteMapOnlyRun(dir, map, shift, trajectory, indices, sample);
  };
  auto score = [&](const std::string& dir) {
    return EvalMapReport(dir, sample, "map vs dense ground-truth depth: 5 frames", tmp);
  };
  write_run(tmp / "exact", Eigen::Vector3f::Zero());
  write_run(tmp / "moved", Eigen::Vector3f(0.0f, 1.0f, 0.0f));
  const nlohmann::json exact = score(tmp / "exact"), moved = score(tmp / "moved");
  EXPECT_EQ(exact["scans"], 5);
  // The reference samples every 4th pixel (0.2 m apart at 20 m), so the distance to the nearest
  // reference point is its spacing, not an error.
  EXPECT_LT(exact["no_alignment"]["median_m"].get<double>(), 0.1) << exact.dump(2);
  EXPECT_GT(exact["no_alignment"]["precision_within_0.20_m"].get<double>(), 0.9);
  EXPECT_GT(moved["no_alignment"]["median_m"].get<double>(), 0.3) << moved.dump(2);
  EXPECT_LT(moved["no_alignment"]["precision_within_0.20_m"].get<double>(), 0.5);
}

// eval-depth scores written depth PNGs against the drive's dense depth and says where the error
// is: predictions made from the truth with a known error per distance band (exact below 10 m,
// 20 % short at 10-20 m, 25 % long at 20-40 m, 10 % short beyond) come back band by band.
TEST(Cli, EvalDepthBreaksTheErrorDownByDistance) {
  TempDir tmp;
  const std::string sample = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  const std::string dir = tmp / "run";
  std::filesystem::create_directories(dir + "/depth");
  const std::vector<int> indices = {0, 1, 2, 3};
  for (size_t j = 0; j < indices.size(); ++j) {
    auto gt = ReadDepthPng(synth_layout::DenseDepthPath(sample, indices[j]));
    ASSERT_TRUE(gt.ok()) << gt.status().message();
    cv::Mat pred = gt->clone();
    const double factor[] = {0.8, 1.25, 0.9}, from[] = {10, 20, 40}, to[] = {20, 40, 1e9};
    for (int b = 0; b < 3; ++b) {
      cv::Mat scaled = *gt * factor[b];
      scaled.copyTo(pred, (*gt >= from[b]) & (*gt < to[b]));
    }
    char name[32];
    std::snprintf(name, sizeof(name), "/depth/%06zu.png", j);
    ASSERT_TRUE(WriteDepthPng(dir + name, pred).ok());
  }
  const nlohmann::json summary = {
      {"source_indices", indices}, {"fps", 10.0}, {"input", {{"path", sample}, {"kind", "kitti_raw"}, {"camera", 2}}}};
  WriteText(dir + "/summary.json", summary.dump());
  CliRun r = Movedepth("eval-depth " + dir + " --input " + sample + " --out " + dir + "/depth_eval.json", tmp);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("GT   10-20   m"), std::string::npos) << r.out;
  const nlohmann::json j = ReadJsonFile(dir + "/depth_eval.json");
  ASSERT_EQ(j["by_range"].size(), 4u) << j.dump(2);
  const double expect_ratio[] = {1.0, 0.8, 1.25, 0.9}, expect_abs_rel[] = {0.0, 0.2, 0.25, 0.1};
  double share = 0;
  for (size_t b = 0; b < 4; ++b) {
    const nlohmann::json& band = j["by_range"][b];
    // Depth PNGs hold 1/256 m steps: a few parts in a thousand at these distances.
    EXPECT_NEAR(band["median_prediction_over_gt"].get<double>(), expect_ratio[b], 0.01) << band.dump();
    EXPECT_NEAR(band["abs_rel_pooled"].get<double>(), expect_abs_rel[b], 0.01) << band.dump();
    EXPECT_GT(band["pixel_share"].get<double>(), 0.0);
    share += band["pixel_share"].get<double>();
  }
  EXPECT_NEAR(share, 1.0, 1e-9);
  EXPECT_EQ(j["by_range"][1]["from_m"], 10.0);
  EXPECT_EQ(j["by_range"][3]["to_m"], 80.0);
  // The whole-image AbsRel is the pixel-weighted mix of the bands (per frame, then averaged).
  EXPECT_GT(j["abs_rel"].get<double>(), 0.05);
  EXPECT_LT(j["abs_rel"].get<double>(), 0.25);
}

// mapping.consistency_window: depth the neighbouring frames do not reproduce stays out of the map;
// summary.json counts the pixels checked and kept, and the thinner map is closer to the truth.
TEST(Cli, ConsistencyCheckKeepsOnlyDepthTheNeighboursReproduce) {
  TempDir tmp;
  const std::string sample = std::string(MOVEDEPTH_SOURCE_DIR) + "/data_samples/sample_drive/synth_sync";
  const std::string common = ShippedSampleReconstruct(16);
  CliRun on = Movedepth(common + " --set mapping.consistency_window=2 --out " + (tmp / "on"), tmp);
  ASSERT_EQ(on.code, 0) << on.err;
  CliRun off = Movedepth(common + " --set mapping.consistency_window=0 --out " + (tmp / "off"), tmp);
  ASSERT_EQ(off.code, 0) << off.err;
  const nlohmann::json s_on = ReadJsonFile(tmp / "on/summary.json"), s_off = ReadJsonFile(tmp / "off/summary.json");
  const size_t checked = s_on["map_consistency_checked_pixels"], kept = s_on["map_consistency_kept_pixels"];
  EXPECT_GT(checked, 16u * 320 * 96 / 2);  // at least half the stride-2 pixels of 16 frames have depth
  EXPECT_GT(kept, checked / 10);
  EXPECT_LT(kept, checked);
  EXPECT_EQ(s_off["map_consistency_checked_pixels"], 0);
  EXPECT_LT(s_on["map_points"].get<size_t>(), s_off["map_points"].get<size_t>());
  auto score = [&](const std::string& dir) {
    CliRun r = Movedepth("eval-map " + dir + " --input " + sample + " --threads 2 --out " + dir + "/map_eval.json", tmp);
    EXPECT_EQ(r.code, 0) << r.err;
    return ReadJsonFile(dir + "/map_eval.json")["no_alignment"];
  };
  const nlohmann::json m_on = score(tmp / "on"), m_off = score(tmp / "off");
  std::printf("sample, 16 frames: map median %.3f m (consistency off %.3f m), precision within 0.5 m %.3f (%.3f)\n",
              m_on["median_m"].get<double>(), m_off["median_m"].get<double>(),
              m_on["precision_within_0.50_m"].get<double>(), m_off["precision_within_0.50_m"].get<double>());
  EXPECT_LT(m_on["median_m"].get<double>(), m_off["median_m"].get<double>());
  EXPECT_GT(m_on["precision_within_0.50_m"].get<double>(), m_off["precision_within_0.50_m"].get<double>());
}

}  // namespace
}  // namespace movedepth
