#include "apps/signals.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <mutex>

namespace sure::cli {
namespace {

constexpr int kSlots = 16;
constexpr size_t kPathMax = 4096;

struct Slot {
  std::atomic<bool> used{false};
  char path[kPathMax];
};

Slot g_slots[kSlots];
std::mutex g_slots_mu;  // writers only; the handler reads the atomics
std::atomic<bool> g_cooperative{false};
std::atomic<int> g_signals{0};
std::atomic<int> g_first{0};

void remove_temps() {
  for (Slot& s : g_slots)
    if (s.used.load()) ::unlink(s.path);
}

extern "C" void on_signal(int sig) {
  int none = 0;
  g_first.compare_exchange_strong(none, sig);
  const int seen = g_signals.fetch_add(1) + 1;
  if (g_cooperative.load() && seen == 1) return;
  remove_temps();
  ::_exit(128 + sig);
}

}  // namespace

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaction(sig, &sa, nullptr);
}

void set_cooperative(bool on) {
  g_cooperative.store(on);
}

bool stop_requested() {
  return g_signals.load() > 0;
}

int stop_signal() {
  return g_first.load();
}

void register_temp(const std::string& path) {
  if (path.size() >= kPathMax) return;
  std::lock_guard<std::mutex> lock(g_slots_mu);
  for (Slot& s : g_slots)
    if (!s.used.load()) {
      std::memcpy(s.path, path.c_str(), path.size() + 1);
      s.used.store(true);
      return;
    }
}

void unregister_temp(const std::string& path) {
  std::lock_guard<std::mutex> lock(g_slots_mu);
  for (Slot& s : g_slots)
    if (s.used.load() && path == s.path) s.used.store(false);
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  unregister_temp(path_);
  ::unlink(path_.c_str());  // before the lock goes: a newcomer then creates a fresh file
  ::close(fd_);
}

std::string OutputLock::Acquire(const std::string& out) {
  path_ = out + ".lock";
  for (int attempt = 0; attempt < 8; ++attempt) {
    const int fd = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return "cannot create " + path_ + ": " + std::strerror(errno);
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd);
      return out + " is being written by another run (" + path_ + " is locked)";
    }
    struct stat held, named;
    if (fstat(fd, &held) == 0 && ::stat(path_.c_str(), &named) == 0 && held.st_ino == named.st_ino &&
        held.st_dev == named.st_dev) {
      fd_ = fd;
      register_temp(path_);
      return "";
    }
    ::close(fd);  // the holder removed it while we opened it: lock the new one
  }
  return "cannot lock " + path_;
}

}  // namespace sure::cli
