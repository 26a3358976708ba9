// Shared helpers for the test executables.
#pragma once

#include <gtest/gtest.h>
#if defined(__SANITIZE_ADDRESS__)
#define MOVEDEPTH_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MOVEDEPTH_TEST_ASAN 1
#endif
#endif
#ifdef MOVEDEPTH_TEST_ASAN
#include <sanitizer/lsan_interface.h>
#endif
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace movedepth::testing {

// A fresh folder under the system temp dir, removed with its content at scope exit.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = (std::filesystem::temp_directory_path() /
             ("movedepth_test_" + std::to_string(::getpid()) + "_" + std::to_string(rd())))
                .string();
    std::filesystem::create_directories(path_);
  }
  // MOVEDEPTH_KEEP_TEST_DIRS=1 keeps the folders (debugging a failed test).
  ~TempDir() {
    if (std::getenv("MOVEDEPTH_KEEP_TEST_DIRS")) return;
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

inline void WriteText(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path) << text;
}

// ../shared/data (or $MOVEDEPTH_SHARED_DATA), or "" when absent.
inline std::string SharedDataDir() {
  const char* env = std::getenv("MOVEDEPTH_SHARED_DATA");
  const std::string dir = env ? env : MOVEDEPTH_SHARED_DATA_DIR;
  return std::filesystem::is_directory(dir + "/kitti_raw") ? dir : "";
}

inline std::string KittiDriveDir() {
  return SharedDataDir() + "/kitti_raw/2011_09_26/2011_09_26_drive_0013_sync";
}

#define MOVEDEPTH_REQUIRE_SHARED_DATA()                                                        \
  if (::movedepth::testing::SharedDataDir().empty())                                           \
  GTEST_SKIP() << "real KITTI data not found at " MOVEDEPTH_SHARED_DATA_DIR                    \
                  " (set MOVEDEPTH_SHARED_DATA); skipping real-data test"

// Under LeakSanitizer, leaks inside the guard's scope are not reported: LibTorch 1.13 leaks ~1 kB
// when its zip reader or unpickler throws on a corrupt file (not ours; tests/fuzz/lsan_fuzz.supp).
// Only the reads of corrupt files in tests are wrapped.
#ifdef MOVEDEPTH_TEST_ASAN
struct IgnoreLeaksHere {
  IgnoreLeaksHere() { __lsan_disable(); }
  ~IgnoreLeaksHere() { __lsan_enable(); }
};
#else
struct IgnoreLeaksHere {
  IgnoreLeaksHere() {}  // user-provided: a guard variable, not an unused one
};
#endif

}  // namespace movedepth::testing
