// Progress reporting for long work: "[stage] 40/144 frames  12.3 fps  ETA 8.5 s".
// On a terminal the line is redrawn in place; otherwise a line is printed at most every
// `min_interval_s` seconds. Writes to stderr; never to stdout (kept for machine output).
#pragma once

#include <chrono>
#include <string>

namespace movedepth {

class Progress {
 public:
  Progress(std::string stage, int total, std::string unit = "frames", double min_interval_s = 1.0);
  // Reports that `done` items are finished.
  void Update(int done);
  // Final line with the total time; idempotent.
  void Finish();
  double ElapsedSeconds() const;
  void set_enabled(bool enabled) { enabled_ = enabled; }

 private:
  std::string stage_;
  std::string unit_;
  int total_;
  int done_ = 0;
  double min_interval_s_;
  bool tty_;
  bool enabled_ = true;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_print_;
};

}  // namespace movedepth
