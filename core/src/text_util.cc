#include "text_util.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <sstream>

namespace movedepth::internal {

std::string Trim(const std::string& s) {
  const char* ws = " \t\r\n";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

Result<std::vector<std::string>> ReadLines(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open file");
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  if (in.bad()) return IoError(path + ": read error");
  return lines;
}

Result<std::vector<double>> ParseNumbers(const std::string& text, const std::string& where) {
  std::vector<double> out;
  std::istringstream in(text);
  std::string token;
  while (in >> token) {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      return ParseError(where + ": '" + token + "' is not a finite number");
    }
    out.push_back(v);
  }
  return out;
}

Result<std::vector<double>> KeyValueFile::Numbers(const std::string& key, size_t count) const {
  auto it = entries.find(key);
  if (it == entries.end()) return NotFound(path + ": key '" + key + "' is missing");
  const std::string where = path + ":" + std::to_string(it->second.line) + ": key '" + key + "'";
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> v, ParseNumbers(it->second.value, where));
  if (v.size() != count) {
    return ParseError(where + " has " + std::to_string(v.size()) + " numbers, expected " +
                      std::to_string(count));
  }
  return v;
}

Result<KeyValueFile> ReadKeyValueFile(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> lines, ReadLines(path));
  KeyValueFile file;
  file.path = path;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string line = Trim(lines[i]);
    if (line.empty()) continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos || colon == 0) {
      return ParseError(path + ":" + std::to_string(i + 1) + ": expected 'KEY: values', got '" +
                        line + "'");
    }
    file.entries[Trim(line.substr(0, colon))] = {static_cast<int>(i + 1), line.substr(colon + 1)};
  }
  if (file.entries.empty()) return ParseError(path + ": file is empty");
  return file;
}

Result<double> ParseKittiTimestamp(const std::string& text, const std::string& where) {
  int year, month, day, hour, minute;
  char frac_buf[64] = {0};
  int second;
  const std::string t = Trim(text);
  if (std::sscanf(t.c_str(), "%d-%d-%d %d:%d:%d.%63s", &year, &month, &day, &hour, &minute,
                  &second, frac_buf) < 6 ||
      month < 1 || month > 12 || day < 1 || day > 31 || hour > 23 || minute > 59 || second > 60) {
    return ParseError(where + ": '" + t + "' is not a timestamp 'YYYY-MM-DD hh:mm:ss.fffffffff'");
  }
  double frac = 0.0;
  if (frac_buf[0] != '\0') {
    const std::string digits(frac_buf);
    if (digits.find_first_not_of("0123456789") != std::string::npos) {
      return ParseError(where + ": '" + t + "' has a malformed fractional second");
    }
    frac = std::strtod(("0." + digits).c_str(), nullptr);
  }
  std::tm tm{};
  tm.tm_year = year - 1900;
  tm.tm_mon = month - 1;
  tm.tm_mday = day;
  tm.tm_hour = hour;
  tm.tm_min = minute;
  tm.tm_sec = second;
  return static_cast<double>(timegm(&tm)) + frac;
}

// One timestamp per frame from a KITTI "YYYY-MM-DD hh:mm:ss.f" file (kitti = true) or plain
// seconds (kitti = false). `offset` skips the lines before the first frame.
Result<std::vector<double>> ReadTimestamps(const std::string& path, size_t offset, size_t count,
                                           bool kitti) {
  MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<std::string> lines, ReadLines(path));
  while (!lines.empty() && Trim(lines.back()).empty()) lines.pop_back();
  if (lines.size() < offset + count) {
    return ParseError(path + ": " + std::to_string(lines.size()) + " timestamps for " +
                      std::to_string(offset + count) + " frames");
  }
  std::vector<double> t;
  for (size_t i = offset; i < offset + count; ++i) {
    const std::string where = path + ":" + std::to_string(i + 1);
    if (kitti) {
      MOVEDEPTH_ASSIGN_OR_RETURN(double s, ParseKittiTimestamp(lines[i], where));
      t.push_back(s);
    } else {
      MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<double> v, ParseNumbers(lines[i], where));
      if (v.size() != 1) return ParseError(where + ": expected one number (seconds)");
      t.push_back(v[0]);
    }
    if (t.size() > 1 && !(t.back() > t[t.size() - 2])) {
      return ParseError(where + ": timestamps must increase");
    }
  }
  return t;
}

}  // namespace movedepth::internal
