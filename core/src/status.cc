#include "movedepth/core/status.h"
#include "movedepth/core/console.h"

#include <cstdio>
#include <cstdlib>
#include <new>

namespace movedepth {

const char* StatusCodeName(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return "OK";
    case StatusCode::kInvalidArgument: return "invalid argument";
    case StatusCode::kNotFound: return "not found";
    case StatusCode::kParseError: return "parse error";
    case StatusCode::kIoError: return "I/O error";
    case StatusCode::kOutOfRange: return "out of range";
    case StatusCode::kUnimplemented: return "unimplemented";
    case StatusCode::kUnavailable: return "unavailable";
    case StatusCode::kInternal: return "internal";
  }
  return "unknown";
}

Status Status::WithContext(const std::string& context) const {
  if (ok()) return *this;
  return Status(code_, context + ": " + message_);
}

std::string Status::ToString() const {
  if (ok()) return "OK";
  return std::string(StatusCodeName(code_)) + ": " + message_;
}

Status StatusFromCurrentException(const std::string& what) {
  try {
    throw;
  } catch (const std::bad_alloc&) {
    return IoError(what + ": out of memory");
  } catch (const std::exception& e) {
    std::string m = e.what();
    const size_t nl = m.find('\n');
    if (nl != std::string::npos) m.resize(nl);  // LibTorch appends a backtrace
    return IoError(what + ": unexpected error: " + m);
  } catch (...) {
    return IoError(what + ": unexpected error (not a std::exception)");
  }
}

void CheckFailed(const char* file, int line, const char* condition, const std::string& detail) {
  std::fprintf(Console(), "movedepth: internal error: %s:%d: check '%s' failed%s%s\n", file, line, condition,
               detail.empty() ? "" : ": ", detail.c_str());
  std::abort();
}

}  // namespace movedepth
