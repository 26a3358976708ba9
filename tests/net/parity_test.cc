// Parity with the authors' implementation: every tensor recorded in
// ../shared/fixtures/movedepth_parity, reproduced by the `official` profile (skipped where the
// fixture folder is absent).
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "movedepth/core/model_profile.h"
#include "movedepth_model.h"
#include "parity_weights.h"
#include "pth_reader.h"

#include <caffe2/serialize/inline_container.h>
#include "test_util.h"

namespace movedepth {
namespace {

std::string FixtureDir() {
  const char* env = std::getenv("MOVEDEPTH_SHARED_DATA");
  const std::string shared = env ? std::string(env) + "/.." : std::string(MOVEDEPTH_SHARED_DATA_DIR) + "/..";
  return shared + "/fixtures/movedepth_parity";
}

bool HaveFixture() { return std::filesystem::exists(FixtureDir() + "/manifest.json"); }

#define REQUIRE_FIXTURE() \
  if (!HaveFixture()) GTEST_SKIP() << "parity fixture not found at " << FixtureDir() << "; skipping"

torch::Tensor LoadBin(const std::string& name, std::vector<int64_t> shape, torch::ScalarType type = torch::kFloat) {
  std::ifstream in(FixtureDir() + "/" + name + ".bin", std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), {});
  torch::Tensor t = torch::empty(shape, torch::TensorOptions().dtype(type));
  EXPECT_EQ(static_cast<size_t>(t.nbytes()), bytes.size()) << name;
  std::memcpy(t.data_ptr(), bytes.data(), std::min<size_t>(bytes.size(), t.nbytes()));
  return t;
}

double RelErr(const torch::Tensor& ours, const torch::Tensor& theirs) {
  const torch::Tensor a = ours.reshape(theirs.sizes()).to(torch::kDouble), b = theirs.to(torch::kDouble);
  return (a - b).abs().max().item<double>() / b.abs().max().item<double>();
}

net::MoveDepthModel OfficialModel() {
  net::MoveDepthModel model(BuiltinModelProfile("official").value());
  testing::FillModel(*model);
  model->eval();
  return model;
}

TEST(Parity, ClosedFormWeightsMatchTheFixtureKeysShapesAndValues) {
  REQUIRE_FIXTURE();
  std::ifstream in(FixtureDir() + "/weights_check.json");
  const nlohmann::json check = nlohmann::json::parse(in);
  net::MoveDepthModel model = OfficialModel();
  std::map<std::string, torch::Tensor> ours;
  for (const auto& child : model->named_children()) {
    for (const auto& kv : child.value()->named_parameters(true)) ours[child.key() + "/" + kv.key()] = kv.value();
    for (const auto& kv : child.value()->named_buffers(true)) ours[child.key() + "/" + kv.key()] = kv.value();
  }
  EXPECT_EQ(ours.size(), check.size());
  EXPECT_EQ(check.size(), 421u);
  for (const auto& [key, entry] : check.items()) {
    auto it = ours.find(key);
    ASSERT_NE(it, ours.end()) << "our model has no " << key;
    std::vector<int64_t> shape = entry["shape"].get<std::vector<int64_t>>();
    EXPECT_EQ(it->second.sizes().vec(), shape) << key;
    if (entry["dtype"] != "float32") continue;
    const torch::Tensor flat = it->second.reshape(-1);
    const auto first5 = entry["first5"].get<std::vector<double>>();
    for (size_t i = 0; i < first5.size() && i < static_cast<size_t>(flat.numel()); ++i) {
      EXPECT_EQ(flat[i].item<float>(), static_cast<float>(first5[i])) << key << "[" << i << "]";
    }
    const double sum = flat.to(torch::kDouble).sum().item<double>();
    EXPECT_NEAR(sum, entry["sum_f64"].get<double>(), 1e-9 * std::max(1.0, std::abs(sum))) << key;
  }
}

TEST(Parity, ImporterLoadsTheGenuinePthFiles) {
  REQUIRE_FIXTURE();
  net::MoveDepthModel reference = OfficialModel();
  net::MoveDepthModel imported(BuiltinModelProfile("official").value());
  for (const std::string module : {"mvs_encoder", "reg3d", "up", "mask_cnn", "pose"}) {
    const std::string path = FixtureDir() + "/" + module + ".pth";
    auto tensors = net::ReadStateDictPth(path);
    ASSERT_TRUE(tensors.ok()) << tensors.status().message();
    ASSERT_TRUE(net::LoadSubmoduleStateDict(*imported, module, *tensors, path).ok());
    for (const auto& [key, t] : *tensors) {
      std::shared_ptr<torch::nn::Module> sub;
      for (const auto& c : reference->named_children()) if (c.key() == module) sub = c.value();
      torch::Tensor expect;
      for (const auto& kv : sub->named_parameters(true)) if (kv.key() == key) expect = kv.value();
      for (const auto& kv : sub->named_buffers(true)) if (kv.key() == key) expect = kv.value();
      ASSERT_TRUE(expect.defined()) << key;
      EXPECT_TRUE(torch::equal(t.to(expect.scalar_type()), expect)) << module << "/" << key;
    }
  }
  // Wrong module and wrong shapes are reported with the key.
  auto up = net::ReadStateDictPth(FixtureDir() + "/up.pth");
  ASSERT_TRUE(up.ok());
  Status wrong = net::LoadSubmoduleStateDict(*imported, "mask_cnn", *up, "up.pth");
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.message().find("does not exist"), std::string::npos) << wrong.message();
  auto notzip = net::ReadStateDictPth(FixtureDir() + "/manifest.json");
  ASSERT_FALSE(notzip.ok());
  EXPECT_NE(notzip.status().message().find("manifest.json"), std::string::npos);
}

// Found by tests/fuzz (pth): a corrupt record inside the zip made PyTorchStreamReader::getRecord
// throw out of ReadStateDictPth. Every single-byte corruption is now a result, never a throw.
// LibTorch 1.13's PyTorchStreamReader throws from its constructor on a corrupt zip after miniz has
// allocated its state, which then leaks (~1 kB a file; not ours, see tests/fuzz/lsan_fuzz.supp).
// Under LeakSanitizer only the reads of corrupt files below are exempt from leak reports.
using testing::IgnoreLeaksHere;  // tests/test_util.h

TEST(Parity, CorruptPthIsAnErrorNotACrash) {
  REQUIRE_FIXTURE();
  std::ifstream in(FixtureDir() + "/mask_cnn.pth", std::ios::binary);
  const std::string bytes(std::istreambuf_iterator<char>(in), {});
  ASSERT_GT(bytes.size(), 1000u);
  testing::TempDir dir;
  int errors = 0, tried = 0;
  for (size_t at = 0; at < bytes.size(); at += bytes.size() / 97 + 1, ++tried) {
    std::string bad = bytes;
    bad[at] = static_cast<char>(bad[at] ^ 0x5A);
    testing::WriteText(dir / "bad.pth", bad);
    Result<net::NamedTensors> r = [&] {
      const IgnoreLeaksHere torch_reader_leak;
      return net::ReadStateDictPth(dir / "bad.pth");
    }();
    if (!r.ok()) {
      ++errors;
      EXPECT_NE(r.status().message().find("bad.pth"), std::string::npos) << r.status().message();
    }
  }
  EXPECT_GT(errors, tried / 4) << errors << " of " << tried;
}

// Found by tests/fuzz (pth): BINPUT ('q') with nothing on the stack read the back of an empty
// vector; BINGET ('h') at the end of the pickle read past it. Both are now named errors.
TEST(Parity, MalformedPicklesAreErrors) {
  testing::TempDir dir;
  const std::pair<std::string, const char*> cases[] = {
      {std::string("\x80\x02q\x00.", 5), "memo put with an empty stack"},
      {std::string("\x80\x02h", 3), "truncated pickle"},
      {std::string("\x80\x02", 2), "no STOP opcode"},
  };
  for (const auto& [pickle, message] : cases) {
    const std::string path = dir / "p.pth";
    {
      caffe2::serialize::PyTorchStreamWriter w(path);
      w.writeRecord("data.pkl", pickle.data(), pickle.size());
      w.writeEndOfFile();
    }
    Result<net::NamedTensors> r = net::ReadStateDictPth(path);
    ASSERT_FALSE(r.ok()) << message;
    EXPECT_NE(r.status().message().find(message), std::string::npos) << r.status().message();
  }
}

// Found by tests/fuzz (pth): a tensor record of 0 bytes passed a null pointer to memcpy, and a
// record whose size is not a multiple of the element size was copied whole into the floor-sized
// tensor (a heap overflow); a view past the record, a negative stride and an overflowing shape
// were left to LibTorch. Each is now checked before any copy.
TEST(Parity, MalformedTensorRecordsAreErrors) {
  testing::TempDir dir;
  auto tuple = [](const std::string& items) { return "(" + items + "t"; };
  auto str = [](const std::string& v) {
    const uint32_t n = static_cast<uint32_t>(v.size());
    return std::string("X") + std::string(reinterpret_cast<const char*>(&n), 4) + v;
  };
  auto long8 = [](int64_t v) { return std::string("\x8a\x08", 2) + std::string(reinterpret_cast<const char*>(&v), 8); };
  // {'w': _rebuild_tensor_v2(storage 'data/0' of floats, offset, size, stride, False)}
  auto pickle = [&](const std::string& size, const std::string& stride, const std::string& offset) {
    const std::string pid = tuple(str("storage") + "ctorch\nFloatStorage\n" + str("0") + str("cpu") + "K\x02") + "Q";
    return std::string("\x80\x02}", 3) + str("w") + "ctorch._utils\n_rebuild_tensor_v2\n" +
           tuple(pid + offset + tuple(size) + tuple(stride) + "\x89") + "Rs.";
  };
  struct Record {
    std::string pickle;
    size_t bytes;
    const char* error;  // nullptr: reads, with `numel` elements
    int64_t numel;
  };
  const std::string k0("K\x00", 2), k1 = "K\x01", k2 = "K\x02", k3 = "K\x03", minus1 = "J\xff\xff\xff\xff";
  const Record cases[] = {
      {pickle(k2, k1, k0), 8, nullptr, 2},
      {pickle(k0, k1, k0), 0, nullptr, 0},  // the fuzzer's finding: an empty record
      {pickle(k1, k1, k0), 5, nullptr, 1},  // 5 bytes hold one float
      {pickle(k3, k1, k0), 8, "reaches element 2 of 2", 0},
      {pickle(k1, k1, k2), 8, "reaches element 2 of 2", 0},
      {pickle(k2, minus1, k0), 8, "negative size or stride", 0},
      {pickle(k1, k1, minus1), 8, "negative offset", 0},
      {pickle(k3, long8(int64_t{1} << 62), k0), 8, "shape overflows", 0},
      {pickle(k2, "", k0), 8, "malformed shape", 0},
  };
  for (const Record& c : cases) {
    const std::string path = dir / "t.pth";
    {
      caffe2::serialize::PyTorchStreamWriter w(path);
      w.writeRecord("data.pkl", c.pickle.data(), c.pickle.size());
      const std::string data(c.bytes, '\x01');
      w.writeRecord("data/0", data.data(), data.size());
      w.writeEndOfFile();
    }
    Result<net::NamedTensors> r = net::ReadStateDictPth(path);
    if (c.error == nullptr) {
      ASSERT_TRUE(r.ok()) << r.status().message();
      ASSERT_EQ(r->size(), 1u);
      EXPECT_EQ((*r)[0].second.numel(), c.numel);
    } else {
      ASSERT_FALSE(r.ok()) << c.error;
      EXPECT_NE(r.status().message().find(c.error), std::string::npos) << r.status().message();
      EXPECT_NE(r.status().message().find("t.pth"), std::string::npos) << r.status().message();
    }
  }
  // The fuzzer's own input (tests/fuzz/regressions/pth): it reads now, its empty tensor included
  // (under the sanitizers this is the check that nothing reads or writes out of bounds).
  const std::string found = std::string(MOVEDEPTH_SOURCE_DIR) + "/tests/fuzz/regressions/pth/empty_tensor_record.pth";
  Result<net::NamedTensors> r = [&] {
    const IgnoreLeaksHere torch_reader_leak;
    return net::ReadStateDictPth(found);
  }();
  if (!r.ok()) {
    EXPECT_NE(r.status().message().find("empty_tensor_record.pth"), std::string::npos) << r.status().message();
  }
}

struct Case {
  const char* name;
  bool fast;
};

class ParityForward : public ::testing::TestWithParam<Case> {};

TEST_P(ParityForward, EveryRecordedTensor) {
  REQUIRE_FIXTURE();
  torch::set_num_threads(2);
  torch::NoGradGuard no_grad;
  net::MoveDepthModel model = OfficialModel();
  net::ForwardInputs in;
  in.cur = LoadBin("input_cur_u8", {1, 3, 192, 640}, torch::kByte).to(torch::kFloat) / 255.0f;
  in.prev = LoadBin("input_prev_u8", {1, 3, 192, 640}, torch::kByte).to(torch::kFloat) / 255.0f;
  in.K_quarter = LoadBin("K_s2", {1, 4, 4});
  in.invK_quarter = LoadBin("invK_s2", {1, 4, 4});
  in.fast_inference = GetParam().fast;
  const net::ForwardOutputs o = model->Forward(in);
  const torch::Tensor aa = LoadBin("pose_axisangle", {1, 2, 1, 3}).index({0, 0, 0}).unsqueeze(0);
  const torch::Tensor tr = LoadBin("pose_translation", {1, 2, 1, 3}).index({0, 0, 0}).unsqueeze(0);
  const std::vector<std::tuple<std::string, torch::Tensor, torch::Tensor>> rows = {
      {"disp_s0", o.disp[0], LoadBin("disp_s0", {1, 1, 192, 640})},
      {"disp_s1", o.disp[1], LoadBin("disp_s1", {1, 1, 96, 320})},
      {"disp_s2", o.disp[2], LoadBin("disp_s2", {1, 1, 48, 160})},
      {"disp_s3", o.disp[3], LoadBin("disp_s3", {1, 1, 24, 80})},
      {"pose_axisangle", o.axisangle, aa},
      {"pose_translation", o.translation, tr},
      {"T_0_to_m1", o.prev_from_cur, LoadBin("T_0_to_m1", {1, 4, 4})},
      {"depth_prior_D0", o.prior, LoadBin("depth_prior_D0", {1, 1, 48, 160})},
      {"depth_hypotheses", o.hypotheses, LoadBin("depth_hypotheses", {1, 16, 48, 160})},
      {"cost_volume_meanG", o.cost_mean_g, LoadBin("cost_volume_meanG", {1, 16, 48, 160})},
      {"unet_prob_P", o.prob, LoadBin("unet_prob_P", {1, 16, 48, 160})},
      {"depth_mvs_quarter", o.depth_mvs_quarter, LoadBin("depth_mvs_quarter", {1, 48, 160})},
      {"depth_mvs_full", o.depth_mvs, LoadBin("depth_mvs_full", {1, 192, 640})},
      {"entropy", o.entropy, LoadBin("entropy", {1, 1, 48, 160})},
      {"uncertainty_U", o.uncertainty, LoadBin("uncertainty_U", {1, 1, 48, 160})},
      {"depth_fuse", o.depth_fuse, LoadBin("depth_fuse", {1, 1, 192, 640})},
  };
  std::printf("parity (%s path): max|ours - theirs| / max|theirs|\n", GetParam().name);
  for (const auto& [name, ours, theirs] : rows) {
    const double e = RelErr(ours, theirs);
    std::printf("  %-20s %.3e\n", name.c_str(), e);
    EXPECT_LE(e, 1e-4) << name;
  }
  EXPECT_NEAR(o.prev_from_cur[0][2][3].item<float>(), 0.0270268f, 1e-6);
  EXPECT_NEAR(o.half_width[0].item<float>(), 0.243241f, 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Paths, ParityForward,
                         ::testing::Values(Case{"aten", false}, Case{"onednn", true}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace movedepth
