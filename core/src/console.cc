#include "movedepth/core/console.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#if defined(__SANITIZE_ADDRESS__)
#define MOVEDEPTH_SANITIZER_RUNTIME 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(undefined_behavior_sanitizer)
#define MOVEDEPTH_SANITIZER_RUNTIME 1
#endif
#endif
#ifdef MOVEDEPTH_SANITIZER_RUNTIME
#include <sanitizer/common_interface_defs.h>
#endif

namespace movedepth {
namespace {

int g_console_fd = -1;   // the original stderr, once captured
int g_private_fd = -1;   // the unlinked temporary file behind descriptor 2
FILE* g_console = nullptr;

bool WriteAll(int fd, const char* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

// Everything in the private file, from its start.
std::string ReadPrivate() {
  std::string out;
  if (g_private_fd < 0) return out;
  char buf[4096];
  for (off_t at = 0;;) {
    const ssize_t r = ::pread(g_private_fd, buf, sizeof buf, at);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    out.append(buf, static_cast<size_t>(r));
    at += r;
  }
  return out;
}

void ClearPrivate() {
  if (g_private_fd < 0) return;
  if (::ftruncate(g_private_fd, 0) != 0) return;
  ::lseek(g_private_fd, 0, SEEK_SET);
}

[[noreturn]] void TerminateToConsole() {
  std::fflush(stderr);
  FlushLibraryOutput();
  ::dup2(g_console_fd, STDERR_FILENO);  // the default handler's message reaches the user
  std::abort();
}

}  // namespace

Status CaptureLibraryOutput() {
  if (g_console_fd >= 0) return Status::Ok();
  const char* tmp = std::getenv("TMPDIR");
  std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/movedepth_stderr_XXXXXX";
  const int priv = ::mkstemp(templ.data());
  if (priv < 0) return IoError(templ + ": cannot create a file for library output (" + std::strerror(errno) + ")");
  ::unlink(templ.c_str());
  std::fflush(stderr);
  const int console = ::fcntl(STDERR_FILENO, F_DUPFD_CLOEXEC, 3);
  if (console < 0 || ::dup2(priv, STDERR_FILENO) < 0) {
    ::close(priv);
    if (console >= 0) ::close(console);
    return IoError(std::string("cannot redirect stderr (") + std::strerror(errno) + ")");
  }
  g_console_fd = console;
  g_private_fd = priv;
  g_console = ::fdopen(::fcntl(console, F_DUPFD_CLOEXEC, 3), "w");
  if (g_console) std::setvbuf(g_console, nullptr, _IONBF, 0);
#ifdef MOVEDEPTH_SANITIZER_RUNTIME
  __sanitizer_set_report_fd(reinterpret_cast<void*>(static_cast<intptr_t>(console)));
#endif
  std::set_terminate(TerminateToConsole);
  return Status::Ok();
}

FILE* Console() { return g_console ? g_console : stderr; }

Status SendLibraryOutputTo(const std::string& path) {
  if (g_console_fd < 0) return Status::Ok();
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return IoError(path + ": cannot open for library output (" + std::strerror(errno) + ")");
  std::fflush(stderr);
  const std::string before = ReadPrivate();
  if (!before.empty()) WriteAll(fd, before.data(), before.size());
  ClearPrivate();
  ::dup2(fd, STDERR_FILENO);
  ::close(fd);
  return Status::Ok();
}

void StopSendingLibraryOutput() {
  if (g_console_fd < 0) return;
  std::fflush(stderr);
  ::dup2(g_private_fd, STDERR_FILENO);
}

void FlushLibraryOutput() {
  if (g_console_fd < 0) return;
  std::fflush(stderr);
  const std::string text = ReadPrivate();
  ClearPrivate();
  if (text.empty()) return;
  std::string out = "movedepth: messages from libraries:\n";
  size_t at = 0;
  while (at < text.size()) {
    size_t nl = text.find('\n', at);
    if (nl == std::string::npos) nl = text.size();
    out += "  | " + text.substr(at, nl - at) + "\n";
    at = nl + 1;
  }
  WriteAll(g_console_fd, out.data(), out.size());
}

}  // namespace movedepth
