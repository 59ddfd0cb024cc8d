// Progress feedback on stderr: a one-line bar redrawn in place when stderr is a terminal (frames, fps, ETA),
// otherwise a plain line every `period_s` seconds and at the end (log-friendly). Disabled with quiet.
#pragma once

#include <chrono>
#include <string>

namespace sure::app {

class Progress {
 public:
  // total <= 0: unknown length (no ETA, no bar).
  Progress(std::string label, int total, bool quiet = false, double period_s = 5.0);
  void Update(int done, const std::string& note = "");
  void Finish(const std::string& note = "");

 private:
  void Print(int done, const std::string& note, bool final);
  std::string label_;
  int total_;
  bool quiet_, tty_;
  double period_;
  std::chrono::steady_clock::time_point start_, last_;
  int last_done_ = 0;
};

}  // namespace sure::app
