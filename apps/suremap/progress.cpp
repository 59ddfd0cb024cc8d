#include "apps/suremap/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace sure::app {

Progress::Progress(std::string label, int total, bool quiet, double period_s)
    : label_(std::move(label)),
      total_(total),
      quiet_(quiet),
      tty_(isatty(fileno(stderr)) != 0),
      period_(period_s) {
  start_ = last_ = std::chrono::steady_clock::now();
}

void Progress::Update(int done, const std::string& note) {
  last_done_ = done;
  if (quiet_) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.1 : period_)) return;
  last_ = now;
  Print(done, note, false);
}

void Progress::Finish(const std::string& note) {
  if (quiet_) return;
  Print(last_done_, note, true);
}

void Progress::Print(int done, const std::string& note, bool final) {
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fps = el > 0 ? done / el : 0.0;
  char eta[32] = "";
  if (total_ > 0 && fps > 0 && !final) std::snprintf(eta, sizeof eta, " ETA %.0fs", (total_ - done) / fps);
  char count[48];
  if (total_ > 0)
    std::snprintf(count, sizeof count, "%d/%d", done, total_);
  else
    std::snprintf(count, sizeof count, "%d", done);
  if (tty_) {
    std::string bar;
    if (total_ > 0) {
      const int width = 24,
                fill = std::clamp(static_cast<int>(width * static_cast<double>(done) / total_), 0, width);
      bar = "[" + std::string(fill, '#') + std::string(width - fill, '.') + "] ";
    }
    std::fprintf(stderr, "\r\033[K%s %s%s frames %.1f fps%s %s%s", label_.c_str(), bar.c_str(), count, fps,
                 eta, note.c_str(), final ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s: %s frames, %.1f fps, %.1f s%s %s\n", label_.c_str(), count, fps, el, eta,
                 note.c_str());
  }
  std::fflush(stderr);
}

}  // namespace sure::app
