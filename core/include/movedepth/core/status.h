// Status and Result<T>: how every user-facing failure (files, calibration, configs, models) is
// reported. Invariant violations inside the program are assertions instead.
//
// A failed Status carries a code and one human-readable line that names the file, line, key or
// frame that is wrong, e.g. "calib_cam_to_cam.txt:12: key 'P_rect_02' has 11 numbers, expected 12".
#pragma once

#include <cassert>
#include <functional>
#include <optional>
#include <string>
#include <utility>

namespace movedepth {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // a value is malformed or out of range
  kNotFound,         // a file, folder, key or frame does not exist
  kParseError,       // a file exists but its content cannot be parsed
  kIoError,          // reading or writing failed at the OS level
  kOutOfRange,       // an index past the end (e.g. end of a video stream)
  kUnimplemented,    // a feature this build does not have
  kUnavailable,      // a peer process (another training rank) is gone or did not answer in time
  kInternal,         // an invariant of ours broke (e.g. training ranks whose weights diverged)
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;  // OK
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // Returns a copy whose message is "<context>: <message>".
  Status WithContext(const std::string& context) const;

  // "<code name>: <message>", or "OK".
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
inline Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status ParseError(std::string m) { return {StatusCode::kParseError, std::move(m)}; }
inline Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
inline Status OutOfRange(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
inline Status Unimplemented(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }
inline Status Unavailable(std::string m) { return {StatusCode::kUnavailable, std::move(m)}; }
inline Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

// Either a value or a failed Status. Accessing value() of a failed result is a programming error.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design
    assert(!status_.ok() && "Result constructed from an OK status without a value");
  }

  bool ok() const { return value_.has_value(); }
  const Status& status() const { return status_; }

  T& value() & {
    assert(ok());
    return *value_;
  }
  const T& value() const& {
    assert(ok());
    return *value_;
  }
  T&& value() && {
    assert(ok());
    return std::move(*value_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::optional<T> value_;
  Status status_;
};

// The failed Status for the exception being handled: "<what>: unexpected error: <first line of
// e.what()>" (LibTorch appends a backtrace), or "<what>: out of memory". Call inside a catch.
Status StatusFromCurrentException(const std::string& what);

// Runs `body` (returning Status or Result<T>); an exception escaping it (LibTorch's c10::Error,
// std::filesystem_error, bad_alloc, ...) becomes a failed Status. The error boundary of the
// torch-free API and of main: no exception reaches the user as a crash.
template <typename F>
auto GuardExceptions(const std::string& what, F&& body) -> decltype(body()) {
  try {
    return body();
  } catch (...) {
    return StatusFromCurrentException(what);
  }
}

// Aborts with the file, line and condition (programming errors only; user input gets a Status).
[[noreturn]] void CheckFailed(const char* file, int line, const char* condition, const std::string& detail);

}  // namespace movedepth

// Invariant check, active in every build type: MOVEDEPTH_CHECK(i < n) << not available; pass a
// detail string with MOVEDEPTH_CHECK_MSG.
#define MOVEDEPTH_CHECK(cond) \
  ((cond) ? static_cast<void>(0) : ::movedepth::CheckFailed(__FILE__, __LINE__, #cond, ""))
#define MOVEDEPTH_CHECK_MSG(cond, detail) \
  ((cond) ? static_cast<void>(0) : ::movedepth::CheckFailed(__FILE__, __LINE__, #cond, (detail)))

// Returns early from the enclosing function when `expr` (a Status) failed.
#define MOVEDEPTH_RETURN_IF_ERROR(expr)         \
  do {                                          \
    ::movedepth::Status _md_status = (expr);    \
    if (!_md_status.ok()) return _md_status;    \
  } while (0)

#define MOVEDEPTH_CONCAT_INNER(a, b) a##b
#define MOVEDEPTH_CONCAT(a, b) MOVEDEPTH_CONCAT_INNER(a, b)
// `MOVEDEPTH_ASSIGN_OR_RETURN(auto x, MakeX());` declares x from a Result or returns its Status.
#define MOVEDEPTH_ASSIGN_OR_RETURN(lhs, expr)                                         \
  auto MOVEDEPTH_CONCAT(_md_result_, __LINE__) = (expr);                              \
  if (!MOVEDEPTH_CONCAT(_md_result_, __LINE__).ok())                                  \
    return MOVEDEPTH_CONCAT(_md_result_, __LINE__).status();                          \
  lhs = std::move(MOVEDEPTH_CONCAT(_md_result_, __LINE__)).value()
