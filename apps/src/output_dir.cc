#include "movedepth/apps/output_dir.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "movedepth/core/file_util.h"

namespace movedepth {
namespace fs = std::filesystem;

Status PrepareOutputDir(const std::string& dir, bool overwrite) {
  if (dir.empty()) return InvalidArgument("--out: no output folder given");
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    return InvalidArgument(dir + ": output path exists and is not a folder");
  }
  if (fs::is_directory(dir, ec) && !fs::is_empty(dir, ec) && !overwrite) {
    return InvalidArgument(dir + ": output folder is not empty (pass --overwrite to replace it)");
  }
  fs::create_directories(dir, ec);
  if (ec) return IoError(dir + ": cannot create output folder (" + ec.message() + ")");
  const std::string probe = dir + "/.write_probe." + std::to_string(::getpid());
  std::FILE* f = std::fopen(probe.c_str(), "wb");
  if (!f) return IoError(dir + ": output folder is not writable");
  std::fclose(f);
  std::remove(probe.c_str());
  return Status::Ok();
}

Status PrepareOutputFile(const std::string& path, bool overwrite) {
  if (fs::exists(path) && !overwrite) return InvalidArgument(path + ": exists (use --overwrite to replace it)");
  std::error_code ec;
  if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path(), ec);
  if (ec) return IoError(path + ": cannot create its folder (" + ec.message() + ")");
  return Status::Ok();
}

std::string FrameFileName(int index, const char* ext) {
  char b[32];
  std::snprintf(b, sizeof(b), "%06d.%s", index, ext);
  return b;
}

}  // namespace movedepth
