#include "movedepth/core/progress.h"
#include "movedepth/core/console.h"

#include <unistd.h>

#include <cstdio>

namespace movedepth {

Progress::Progress(std::string stage, int total, std::string unit, double min_interval_s)
    : stage_(std::move(stage)),
      unit_(std::move(unit)),
      total_(total),
      min_interval_s_(min_interval_s),
      tty_(::isatty(fileno(Console())) != 0),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

double Progress::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Update(int done) {
  done_ = done;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since < (tty_ ? 0.1 : min_interval_s_) && done < total_) return;
  last_print_ = now;
  const double t = ElapsedSeconds();
  const double rate = t > 0 ? done / t : 0.0;
  const double eta = rate > 0 && total_ > done ? (total_ - done) / rate : 0.0;
  std::fprintf(Console(), "%s[%s] %d/%d %s  %.1f %s/s  ETA %.1f s%s", tty_ ? "\r" : "",
               stage_.c_str(), done, total_, unit_.c_str(), rate, unit_.c_str(), eta,
               tty_ ? "   " : "\n");
  std::fflush(Console());
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (!enabled_) return;
  std::fprintf(Console(), "%s[%s] %d %s in %.2f s\n", tty_ ? "\r" : "", stage_.c_str(), done_,
               unit_.c_str(), ElapsedSeconds());
}

}  // namespace movedepth
