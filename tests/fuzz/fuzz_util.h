// Helpers shared by the libFuzzer targets (tests/fuzz/*_fuzz.cc). The project's parsers read
// files, so each input is written to a private scratch folder (tmpfs where available) and the
// parser is called on that path, exactly as a user's file would be read.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace movedepth::fuzz {

// This process's scratch folder (under $MOVEDEPTH_FUZZ_TMP, else /dev/shm, else /tmp); removed
// when the process exits normally.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* base = std::getenv("MOVEDEPTH_FUZZ_TMP");
    std::string root = base ? base : (std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp");
    std::string templ = root + "/movedepth_fuzz_XXXXXX";
    std::vector<char> buf(templ.begin(), templ.end());
    buf.push_back('\0');
    if (!mkdtemp(buf.data())) {
      std::perror("movedepth fuzz: mkdtemp");
      std::abort();
    }
    static std::string made(buf.data());
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(made, ec);
    });
    return made;
  }();
  return dir;
}

// Writes `bytes` to `name` inside the scratch folder (creating subfolders) and returns the path.
inline std::string WriteFile(const std::string& name, std::string_view bytes) {
  const std::filesystem::path path = std::filesystem::path(ScratchDir()) / name;
  std::filesystem::create_directories(path.parent_path());
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) {
    std::perror(path.c_str());
    std::abort();
  }
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) std::abort();
  std::fclose(f);
  return path.string();
}

inline std::string WriteFile(const std::string& name, const uint8_t* data, size_t size) {
  return WriteFile(name, std::string_view(reinterpret_cast<const char*>(data), size));
}

// Splits an input made of several files joined by kFileSeparator (the seed corpora are written
// that way); at most `max_parts` parts, the last one taking the rest.
inline constexpr std::string_view kFileSeparator = "\n==> next file <==\n";
inline std::vector<std::string_view> SplitFiles(const uint8_t* data, size_t size, size_t max_parts) {
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> parts;
  while (parts.size() + 1 < max_parts) {
    const size_t at = rest.find(kFileSeparator);
    if (at == std::string_view::npos) break;
    parts.push_back(rest.substr(0, at));
    rest.remove_prefix(at + kFileSeparator.size());
  }
  parts.push_back(rest);
  return parts;
}

}  // namespace movedepth::fuzz
