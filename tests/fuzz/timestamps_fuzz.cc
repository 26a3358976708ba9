// Fuzz target: frame timestamp files, KITTI ("YYYY-MM-DD hh:mm:ss.f") and plain seconds.
#include <algorithm>

#include "fuzz_util.h"
#include "text_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace movedepth;
  const std::string path = fuzz::WriteFile("timestamps.txt", data, size);
  const size_t lines = std::count(data, data + size, static_cast<uint8_t>('\n')) + 1;
  for (bool kitti : {true, false}) {
    (void)internal::ReadTimestamps(path, 0, lines, kitti);
    (void)internal::ReadTimestamps(path, 1, lines > 1 ? lines - 1 : 1, kitti);
    (void)internal::ReadTimestamps(path, 0, lines + 1, kitti);
  }
  return 0;
}
