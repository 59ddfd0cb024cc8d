#include "apps/suremap/online/progress.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "runtime/format/status.h"

namespace sure::app {
namespace {

// stderr's terminal width (TIOCGWINSZ, else $COLUMNS, else 80).
int TerminalColumns() {
  winsize ws{};
  if (ioctl(fileno(stderr), TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0) return ws.ws_col;
  const char* c = std::getenv("COLUMNS");
  const int n = c ? std::atoi(c) : 0;
  return n > 0 ? n : 80;
}

}  // namespace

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
    // One terminal row, never more: a wrapped line would not be redrawn by "\r" (each redraw would add a
    // line). The bar goes first when the terminal is narrow, then the line is cut.
    const int cols = TerminalColumns();
    const std::string text = std::string(count) + " frames " + strformat("%.1f fps", fps) + eta + " " + note;
    std::string bar;
    if (total_ > 0 && static_cast<int>(label_.size() + text.size()) + 28 < cols) {
      const int width = 24,
                fill = std::clamp(static_cast<int>(width * static_cast<double>(done) / total_), 0, width);
      bar = "[" + std::string(fill, '#') + std::string(width - fill, '.') + "] ";
    }
    std::string line = label_ + " " + bar + text;
    if (static_cast<int>(line.size()) > cols - 1) line.resize(std::max(0, cols - 1));
    std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), final ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s: %s frames, %.1f fps, %.1f s%s %s\n", label_.c_str(), count, fps, el, eta,
                 note.c_str());
  }
  std::fflush(stderr);
}

}  // namespace sure::app
