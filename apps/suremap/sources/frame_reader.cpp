#include "apps/suremap/sources/frame_reader.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <filesystem>
#include <mutex>
#include <thread>

#include "apps/signals.h"
#include "apps/suremap/common/cli_util.h"
#include "runtime/image/y4m.h"
#include "surecore/io/atomic_file.h"

namespace sure::app {
namespace {

namespace fs = std::filesystem;

Status ListFolder(const std::string& src, std::vector<std::string>* files) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(src, ec)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") files->push_back(e.path().string());
  }
  if (ec) return Status::Error("cannot list " + src + ": " + ec.message());
  std::sort(files->begin(), files->end());
  if (files->empty()) return Status::Error("no .jpg/.jpeg/.png images in " + src);
  return Status::Ok();
}

// Image files, decoded when asked for.
class FileReader : public FrameReader {
 public:
  FileReader(std::string input, std::vector<std::string> files, bool folder)
      : input_(std::move(input)), files_(std::move(files)), folder_(folder) {}
  int frames() const override { return static_cast<int>(files_.size()); }
  std::string input() const override { return input_; }
  const std::vector<std::string>* files() const override { return &files_; }
  std::string describe() const override { return folder_ ? "image folder" : "image list"; }
  Status Next(ImageU8* img, int* number, std::string* name, bool* end) override {
    *end = stop_ || next_ >= frames();
    if (*end) return Status::Ok();
    *number = next_;
    *name = files_[next_];
    ++next_;
    return load_image(*name, img);
  }
  bool Reread(int number, ImageU8* img) const override {
    return number >= 0 && number < frames() && load_image(files_[number], img).ok();
  }
  void Stop() override { stop_ = true; }

 private:
  std::string input_;
  std::vector<std::string> files_;
  bool folder_;
  int next_ = 0;
  bool stop_ = false;
};

// Buffered reads from a file descriptor that give up when `stop` is set (polled every 100 ms), so a reader
// thread blocked on a silent pipe can still be joined.
class FdInput {
 public:
  FdInput(int fd, const std::atomic<bool>* stop) : fd_(fd), stop_(stop) {}
  // Up to n bytes; fewer only at the end of the input (or on a stop / read error, then *error is set).
  size_t Read(uint8_t* dst, size_t n, std::string* error) {
    size_t got = 0;
    while (got < n) {
      if (pos_ == end_ && !Fill(error)) break;
      const size_t k = std::min(n - got, end_ - pos_);
      std::memcpy(dst + got, buf_ + pos_, k);
      pos_ += k;
      got += k;
    }
    return got;
  }
  // A line without its '\n', at most max bytes; false at the end of the input before any byte.
  bool ReadLine(std::string* line, size_t max, bool* too_long, std::string* error) {
    line->clear();
    *too_long = false;
    for (;;) {
      if (pos_ == end_ && !Fill(error)) return !line->empty();
      const char c = static_cast<char>(buf_[pos_++]);
      if (c == '\n') return true;
      if (line->size() >= max) {
        *too_long = true;
        return true;
      }
      line->push_back(c);
    }
  }
  int64_t consumed() const { return consumed_ - static_cast<int64_t>(end_ - pos_); }

 private:
  bool Fill(std::string* error) {
    while (!(stop_ && stop_->load())) {
      pollfd p{fd_, POLLIN, 0};
      const int r = poll(&p, 1, 100);
      if (r < 0 && errno != EINTR) return (*error = std::strerror(errno)), false;
      if (r <= 0) continue;
      const ssize_t n = read(fd_, buf_, sizeof buf_);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (n < 0) return (*error = std::strerror(errno)), false;
      if (n == 0) return false;
      pos_ = 0;
      end_ = static_cast<size_t>(n);
      consumed_ += n;
      return true;
    }
    return false;
  }
  int fd_;
  const std::atomic<bool>* stop_;
  uint8_t buf_[1 << 16];
  size_t pos_ = 0, end_ = 0;
  int64_t consumed_ = 0;
};

const char* ChromaName(Y4mChroma c) {
  return c == Y4mChroma::c420   ? "4:2:0"
         : c == Y4mChroma::c422 ? "4:2:2"
         : c == Y4mChroma::c444 ? "4:4:4"
                                : "mono";
}

// A y4m file or stdin. The header is read by Open; frames are read and decoded on a thread into a queue.
class Y4mReader : public FrameReader {
 public:
  ~Y4mReader() override {
    Stop();
    if (thread_.joinable()) thread_.join();
    if (fd_ > 0) close(fd_);
  }
  Status Open(const std::string& path, bool realtime);
  int frames() const override { return frames_; }
  std::string input() const override { return path_; }
  std::string describe() const override {
    return strformat("y4m %dx%d %s %s range, %d/%d fps", h_.width, h_.height, ChromaName(h_.chroma),
                     h_.full_range ? "full" : "limited", h_.fps_num, h_.fps_den);
  }
  Status Next(ImageU8* img, int* number, std::string* name, bool* end) override;
  bool Reread(int number, ImageU8* img) const override;
  int dropped() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return dropped_;
  }
  void Stop() override {
    stop_ = true;
    cv_.notify_all();
  }

 private:
  struct Item {
    int number = 0;
    ImageU8 img;
  };
  void Loop();
  Status ReadFrame(int number, std::vector<uint8_t>* planes);
  void Put(Item&& it);

  std::string path_;
  int fd_ = -1;
  bool realtime_ = false, seekable_ = false;
  Y4mHeader h_;
  int64_t header_bytes_ = 0;  // through the header's '\n'
  int frames_ = -1;
  std::atomic<bool> stop_{false};
  std::unique_ptr<FdInput> in_;
  std::thread thread_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Item> queue_;
  bool finished_ = false;  // the reader thread is done (end of input or error_)
  Status error_;
  int dropped_ = 0;
};

Status Y4mReader::Open(const std::string& path, bool realtime) {
  path_ = path == "-" ? "stdin" : path;
  realtime_ = realtime;
  fd_ = path == "-" ? 0 : open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) return Status::Error("cannot open " + path + ": " + std::strerror(errno));
  in_ = std::make_unique<FdInput>(fd_, &stop_);
  std::string line, err;
  bool too_long = false;
  if (!in_->ReadLine(&line, kY4mMaxLine, &too_long, &err))
    return Status::Error(path_ + ": empty input" + (err.empty() ? "" : ": " + err) +
                         " (expected a y4m stream)");
  if (too_long) return Status::Error(path_ + ": y4m: header line longer than 4096 bytes");
  if (Status st = parse_y4m_header(line, &h_); !st.ok()) return Status::Error(path_ + ": " + st.message());
  header_bytes_ = in_->consumed();
  struct stat sb {};
  if (fd_ != 0 && fstat(fd_, &sb) == 0 && S_ISREG(sb.st_mode)) {
    const int64_t per = 6 + static_cast<int64_t>(h_.frame_bytes()), body = sb.st_size - header_bytes_;
    seekable_ = true;  // frames with bare "FRAME" lines: the length and the frame offsets are known
    if (body > 0 && body % per == 0 && body / per < (1 << 30)) frames_ = static_cast<int>(body / per);
  }
  thread_ = std::thread([this] { Loop(); });
  return Status::Ok();
}

// Frame `number`'s line and planes.
Status Y4mReader::ReadFrame(int number, std::vector<uint8_t>* planes) {
  std::string line, err;
  bool too_long = false;
  if (!in_->ReadLine(&line, kY4mMaxLine, &too_long, &err)) return Status::Ok();  // clean end: planes empty
  if (line.rfind("YUV4MPEG2", 0) == 0) {
    Y4mHeader h2;
    const bool parsed = parse_y4m_header(line, &h2).ok();
    return Status::Error(strformat(
        "%s: frame %d: a new stream header%s; a stream keeps one size", path_.c_str(), number,
        parsed ? strformat(" (%dx%d after %dx%d)", h2.width, h2.height, h_.width, h_.height).c_str() : ""));
  }
  if (too_long)
    return Status::Error(strformat("%s: frame %d: frame line longer than 4096 bytes", path_.c_str(), number));
  if (Status st = parse_y4m_frame_line(line); !st.ok())
    return Status::Error(strformat("%s: frame %d: %s", path_.c_str(), number, st.message().c_str()));
  planes->resize(h_.frame_bytes());
  const size_t got = in_->Read(planes->data(), planes->size(), &err);
  if (stop_) return planes->clear(), Status::Ok();
  if (got != planes->size())
    return Status::Error(strformat("%s: frame %d truncated: %zu of %zu bytes%s", path_.c_str(), number, got,
                                   planes->size(), err.empty() ? "" : (": " + err).c_str()));
  return Status::Ok();
}

void Y4mReader::Put(Item&& it) {
  std::unique_lock<std::mutex> lock(mu_);
  if (realtime_ && static_cast<int>(queue_.size()) >= kQueueFrames) {
    queue_.pop_front();  // the model is behind: the oldest waiting frame is dropped
    ++dropped_;
  }
  cv_.wait(lock, [&] { return stop_ || static_cast<int>(queue_.size()) < kQueueFrames; });
  queue_.push_back(std::move(it));
  cv_.notify_all();
}

void Y4mReader::Loop() {
  std::vector<uint8_t> planes;
  Status st;
  for (int number = 0; !stop_; ++number) {
    planes.clear();
    st = ReadFrame(number, &planes);
    if (st.ok() && planes.empty() && number == 0)
      st = Status::Error(path_ + ": y4m: no frame after the header");
    if (!st.ok() || planes.empty()) break;
    Item it;
    it.number = number;
    y4m_to_rgb(h_, planes.data(), &it.img);
    Put(std::move(it));
  }
  std::lock_guard<std::mutex> lock(mu_);
  error_ = st;
  finished_ = true;
  cv_.notify_all();
}

Status Y4mReader::Next(ImageU8* img, int* number, std::string* name, bool* end) {
  std::unique_lock<std::mutex> lock(mu_);
  // A live stream may wait long for its next frame: a signal must not wait with it.
  while (!cv_.wait_for(lock, std::chrono::milliseconds(100),
                       [&] { return stop_ || finished_ || !queue_.empty(); }))
    if (cli::stop_requested()) {
      stop_ = true;
      cv_.notify_all();
    }
  *end = false;
  if (!queue_.empty() && !stop_) {
    *img = std::move(queue_.front().img);
    *number = queue_.front().number;
    queue_.pop_front();
    *name = strformat("%s frame %d", path_.c_str(), *number);
    cv_.notify_all();
    return Status::Ok();
  }
  *end = true;
  return stop_ ? Status::Ok() : error_;
}

bool Y4mReader::Reread(int number, ImageU8* img) const {
  if (!seekable_ || number < 0) return false;
  const int64_t per = 6 + static_cast<int64_t>(h_.frame_bytes());
  std::vector<uint8_t> buf(static_cast<size_t>(per));
  if (pread(fd_, buf.data(), buf.size(), header_bytes_ + number * per) != per) return false;
  if (std::memcmp(buf.data(), "FRAME\n", 6) != 0) return false;
  y4m_to_rgb(h_, buf.data() + 6, img);
  return true;
}

}  // namespace

Status ListImages(const std::string& src, std::vector<std::string>* files) {
  std::error_code ec;
  files->clear();
  if (fs::is_directory(src, ec)) return ListFolder(src, files);
  if (!fs::is_regular_file(src, ec))
    return Status::Error(src + " is neither a folder, a list file nor a .y4m");
  std::string text;
  SURE_RETURN_IF_ERROR(core::ReadFileToString(src, &text, core::kMaxTextBytes));
  const fs::path base = fs::path(src).parent_path();
  size_t pos = 0;
  for (int lineno = 1; pos < text.size(); ++lineno) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (line.find('\0') != std::string::npos)
      return Status::Error(strformat("%s:%d: a NUL byte in the line", src.c_str(), lineno));
    fs::path p(line);
    if (p.is_relative()) p = base / p;
    if (!fs::is_regular_file(p, ec))
      return Status::Error(strformat("%s:%d: no such image %s", src.c_str(), lineno, p.string().c_str()));
    files->push_back(p.string());
  }
  if (files->empty()) return Status::Error("list " + src + " names no images");
  return Status::Ok();
}

Status OpenFrameReader(const std::string& images, bool realtime, std::unique_ptr<FrameReader>* out) {
  std::string ext = fs::path(images).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (images == "-" || ext == ".y4m") {
    auto r = std::make_unique<Y4mReader>();
    SURE_RETURN_IF_ERROR(r->Open(images, realtime));
    *out = std::move(r);
    return Status::Ok();
  }
  std::vector<std::string> files;
  SURE_RETURN_IF_ERROR(ListImages(images, &files));
  std::error_code ec;
  *out = std::make_unique<FileReader>(images, std::move(files), fs::is_directory(images, ec));
  return Status::Ok();
}

}  // namespace sure::app
