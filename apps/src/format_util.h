// Internal: printf-style formatting of up to four numbers into a std::string (report tables).
#pragma once

#include <cstdio>
#include <string>

namespace movedepth {

inline std::string Fmt(const char* format, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof(buf), format, a, b, c, d);
  return buf;
}

}  // namespace movedepth
