#include "weights_tools/surew_writer.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "kernels/gemm/q8_block.h"
#include "runtime/format/crc32.h"
#include "runtime/format/surew_format.h"

namespace sure::wt {
namespace {

template <class T>
void append(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

}  // namespace

std::string SurewWriter::temp_path(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid());
}

SurewWriter::~SurewWriter() {
  abandon();
}

void SurewWriter::abandon() {
  if (f_) {
    std::fclose(f_);
    f_ = nullptr;
  }
  if (!tmp_.empty()) {
    std::remove(tmp_.c_str());
    tmp_.clear();
  }
}

Status SurewWriter::put(const void* data, uint64_t n) {
  if (n && std::fwrite(data, 1, n, f_) != n) {
    const int err = errno;
    abandon();
    return Status::Error(strformat("cannot write %s: %s", path_.c_str(), std::strerror(err)));
  }
  pos_ += n;
  return Status::Ok();
}

Status SurewWriter::pad_to(uint64_t offset) {
  static const char zeros[surew::kAlign] = {};
  SURE_CHECK(offset >= pos_ && offset - pos_ < surew::kAlign);
  return put(zeros, offset - pos_);
}

Status SurewWriter::begin(const std::string& path, const Arch& arch, std::vector<SurewEntry> entries) {
  SURE_CHECK(!f_);
  path_ = path;
  entries_ = std::move(entries);
  if (entries_.size() > surew::kMaxTensors) return Status::Error("too many tensors for a .surew file");
  const std::string arch_json = arch_to_json(arch);

  std::string table;
  std::vector<size_t> offset_slots, crc_slots;
  for (const auto& e : entries_) {
    if (e.name.empty() || e.name.size() > surew::kMaxNameBytes || e.shape.size() > surew::kMaxRank)
      return Status::Error(strformat("tensor %s: name or rank not representable in .surew", e.name.c_str()));
    if (e.dtype == DType::q8 && e.shape.size() < 2)
      return Status::Error(strformat("tensor %s: q8 needs rank >= 2", e.name.c_str()));
    append<uint16_t>(&table, static_cast<uint16_t>(e.name.size()));
    table += e.name;
    append<uint8_t>(&table, static_cast<uint8_t>(e.dtype));
    append<uint8_t>(&table, static_cast<uint8_t>(e.shape.size()));
    for (int64_t d : e.shape) append<int64_t>(&table, d);
    offset_slots.push_back(table.size());
    append<uint64_t>(&table, 0);  // offset, filled below
    append<uint64_t>(&table, static_cast<uint64_t>(tensor_nbytes(e.dtype, e.shape)));
    crc_slots.push_back(table.size());
    append<uint32_t>(&table, 0);  // crc32, filled by finish()
  }
  const uint64_t table_off = surew::kHeaderBytes + arch_json.size();
  uint64_t off = surew::align_up(table_off + table.size());
  for (size_t i = 0; i < entries_.size(); ++i) {
    const uint64_t n = static_cast<uint64_t>(tensor_nbytes(entries_[i].dtype, entries_[i].shape));
    offsets_.push_back(off);
    sizes_.push_back(n);
    std::memcpy(table.data() + offset_slots[i], &off, 8);
    off = surew::align_up(off + n);
  }
  file_bytes_ = off;

  std::string header;
  header.append(surew::kMagic, 8);
  append<uint32_t>(&header, surew::kVersion);
  append<uint32_t>(&header, static_cast<uint32_t>(surew::kHeaderBytes));
  append<uint64_t>(&header, file_bytes_);
  append<uint64_t>(&header, surew::kHeaderBytes);
  append<uint64_t>(&header, arch_json.size());
  append<uint64_t>(&header, table_off);
  append<uint64_t>(&header, table.size());
  append<uint32_t>(&header, static_cast<uint32_t>(entries_.size()));
  append<uint32_t>(&header, 0);  // header_crc, filled by finish()
  SURE_CHECK(header.size() == surew::kHeaderBytes);
  meta_ = header + arch_json + table;
  crc_slots_.clear();
  for (size_t s : crc_slots) crc_slots_.push_back(table_off + s);
  crcs_.assign(entries_.size(), 0);

  // temp_path(path), created exclusively (docs/cli.md); a stale one of a dead process of the same pid is
  // replaced.
  tmp_ = temp_path(path);
  const auto create = [&] { return ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644); };
  int fd = create();
  if (fd < 0 && errno == EEXIST && ::unlink(tmp_.c_str()) == 0) fd = create();
  if (fd < 0) {
    const int err = errno;
    const std::string tmp = tmp_;
    tmp_.clear();
    return Status::Error(strformat("cannot create %s: %s", tmp.c_str(), std::strerror(err)));
  }
  f_ = fdopen(fd, "wb");
  if (!f_) {
    ::close(fd);
    abandon();
    return Status::Error(strformat("cannot open a temporary file beside %s", path.c_str()));
  }
  std::setvbuf(f_, nullptr, _IOFBF, 1 << 22);
  pos_ = 0;
  SURE_RETURN_IF_ERROR(put(meta_.data(), meta_.size()));
  cur_ = 0;
  cur_done_ = 0;
  // Skip empty tensors at the start, position at the first blob.
  while (cur_ < entries_.size() && sizes_[cur_] == 0) ++cur_;
  if (cur_ < entries_.size()) SURE_RETURN_IF_ERROR(pad_to(offsets_[cur_]));
  return Status::Ok();
}

Status SurewWriter::write(const void* data, uint64_t n) {
  SURE_CHECK(f_);
  const auto* p = static_cast<const uint8_t*>(data);
  while (n > 0) {
    if (cur_ >= entries_.size()) return Status::Error("SurewWriter: more data than the table describes");
    const uint64_t k = std::min(n, sizes_[cur_] - cur_done_);
    crcs_[cur_] = crc32(p, k, crcs_[cur_]);
    SURE_RETURN_IF_ERROR(put(p, k));
    p += k;
    n -= k;
    cur_done_ += k;
    if (cur_done_ == sizes_[cur_]) {
      cur_done_ = 0;
      ++cur_;
      while (cur_ < entries_.size() && sizes_[cur_] == 0) ++cur_;
      SURE_RETURN_IF_ERROR(pad_to(cur_ < entries_.size() ? offsets_[cur_] : file_bytes_));
    }
  }
  return Status::Ok();
}

Status SurewWriter::write_q8(const float* values, const std::vector<int64_t>& shape) {
  const Q8Layout l = q8_layout(shape);
  std::vector<int8_t> plane(static_cast<size_t>(l.plane_bytes()));
  std::vector<float> scales(static_cast<size_t>(l.rows * l.blocks));
  constexpr int64_t B = kernels::kQ8Block;
  for (int64_t r = 0; r < l.rows; ++r)
    for (int64_t b = 0; b < l.blocks; ++b)
      scales[r * l.blocks + b] =
          kernels::quantize_q8_block(values + r * l.cols + b * B, int(std::min(B, l.cols - b * B)),
                                     plane.data() + r * l.row_stride() + b * B);
  SURE_RETURN_IF_ERROR(write(plane.data(), plane.size()));
  return write(scales.data(), scales.size() * 4);
}

Status SurewWriter::finish() {
  SURE_CHECK(f_);
  if (cur_ != entries_.size()) {
    abandon();
    return Status::Error(strformat("SurewWriter: tensor %s was not written", entries_[cur_].name.c_str()));
  }
  if (pos_ < file_bytes_) SURE_RETURN_IF_ERROR(pad_to(file_bytes_));
  for (size_t i = 0; i < entries_.size(); ++i) std::memcpy(meta_.data() + crc_slots_[i], &crcs_[i], 4);
  const uint32_t header_crc = crc32(meta_.data(), meta_.size());  // its own field is still 0
  std::memcpy(meta_.data() + surew::kOffHeaderCrc, &header_crc, 4);
  if (std::fseek(f_, 0, SEEK_SET) != 0) {
    abandon();
    return Status::Error(strformat("cannot write %s: seek failed", path_.c_str()));
  }
  SURE_RETURN_IF_ERROR(put(meta_.data(), meta_.size()));
  const bool flushed = std::fflush(f_) == 0 && fsync(fileno(f_)) == 0;
  const bool closed = std::fclose(f_) == 0;
  f_ = nullptr;
  if (!flushed || !closed) {
    abandon();
    return Status::Error(strformat("cannot write %s (disk full?)", path_.c_str()));
  }
  if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const int err = errno;
    abandon();
    return Status::Error(
        strformat("cannot rename the temporary file to %s: %s", path_.c_str(), std::strerror(err)));
  }
  tmp_.clear();
  return Status::Ok();
}

}  // namespace sure::wt
