#include "movedepth/core/thread_wait.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <system_error>

namespace movedepth {

void RestartWithOpenMpSpinCount(char** argv) {
  if (argv == nullptr || argv[0] == nullptr) return;
  if (std::getenv("OMP_WAIT_POLICY") != nullptr || std::getenv("GOMP_SPINCOUNT") != nullptr) return;
  // Only where /proc/self/exe is this program: started through the dynamic loader, valgrind or an
  // emulator it is that tool, which would take the arguments for something else.
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec || exe.filename() != std::filesystem::path(argv[0]).filename()) return;
  if (setenv("GOMP_SPINCOUNT", "3000", 0) != 0) return;
  execv("/proc/self/exe", argv);  // returns only on failure
  unsetenv("GOMP_SPINCOUNT");     // the running libgomp keeps its default: say so
}

std::string OpenMpWaitSetting() {
  if (const char* s = std::getenv("GOMP_SPINCOUNT")) return std::string("GOMP_SPINCOUNT=") + s;
  if (const char* p = std::getenv("OMP_WAIT_POLICY")) return std::string("OMP_WAIT_POLICY=") + p;
  return "libgomp default";
}

}  // namespace movedepth
