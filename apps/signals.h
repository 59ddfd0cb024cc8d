// SIGINT, SIGTERM, SIGHUP and SIGQUIT for every command (installed by dispatch()).
//
// A command whose loop polls stop_requested() (the online runner) calls set_cooperative(true): the first
// signal then only sets the flag, and the command ends cleanly, its outputs complete for what it has seen.
// Otherwise, and on a second signal, the handler removes every registered temporary file and ends the process
// with 128 + signal.
#pragma once

#include <string>

namespace sure::cli {

void install_signal_handlers();
void set_cooperative(bool on);
bool stop_requested();
int stop_signal();  // the first signal received, 0 while none

// Temporary files a signal must not leave behind (at most 16 at once; longer paths than 4095 bytes are not
// tracked). Removal in the handler uses unlink(), which is async-signal-safe.
void register_temp(const std::string& path);
void unregister_temp(const std::string& path);

// An exclusive lock on an output file for the whole command: OUT.lock beside it, flock'ed, removed at the end
// (and by the signal handler), so that a second command writing the same OUT is refused while the first runs.
class OutputLock {
 public:
  OutputLock() = default;
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  // "" once held, else the one-line error.
  std::string Acquire(const std::string& out);

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace sure::cli
