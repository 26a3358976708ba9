// Internal helpers for the text formats the loaders read. Every error names the file and line.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "movedepth/core/status.h"

namespace movedepth::internal {

// Reads a text file into lines (without '\n'; a trailing '\r' is dropped).
Result<std::vector<std::string>> ReadLines(const std::string& path);

// Parses whitespace-separated numbers; `where` ("file:line") prefixes the error.
Result<std::vector<double>> ParseNumbers(const std::string& text, const std::string& where);

// A "KEY: v1 v2 ..." calibration file (KITTI). Values keep their line number for errors.
struct KeyValueLine {
  int line = 0;
  std::string value;
};
struct KeyValueFile {
  std::string path;
  std::map<std::string, KeyValueLine> entries;

  bool Has(const std::string& key) const { return entries.count(key) > 0; }
  // Exactly `count` numbers under `key`, or an error naming file, line and key.
  Result<std::vector<double>> Numbers(const std::string& key, size_t count) const;
};
Result<KeyValueFile> ReadKeyValueFile(const std::string& path);

// "2011-09-26 13:10:51.168593664" (KITTI timestamps, UTC) -> seconds since the Unix epoch.
Result<double> ParseKittiTimestamp(const std::string& text, const std::string& where);

std::string Trim(const std::string& s);

// One timestamp per frame from a KITTI "YYYY-MM-DD hh:mm:ss.f" file (kitti = true) or plain
// seconds (kitti = false): lines [offset, offset + count), strictly increasing. Errors name the
// file and line.
Result<std::vector<double>> ReadTimestamps(const std::string& path, size_t offset, size_t count, bool kitti);

}  // namespace movedepth::internal
