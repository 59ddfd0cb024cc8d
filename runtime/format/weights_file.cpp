#include "runtime/format/weights_file.h"

#include <algorithm>
#include <cstring>

#include "runtime/format/crc32.h"
#include "runtime/format/surew_format.h"

namespace sure {
namespace {

// Bounded little-endian cursor over [p, p+n).
class Cursor {
 public:
  Cursor(const uint8_t* p, uint64_t n) : p_(p), n_(n) {}
  bool read(void* dst, uint64_t k) {
    if (k > n_ - pos_) return false;
    std::memcpy(dst, p_ + pos_, k);
    pos_ += k;
    return true;
  }
  template <class T>
  bool get(T* v) {
    return read(v, sizeof(T));
  }
  bool done() const { return pos_ == n_; }

 private:
  const uint8_t* p_;
  uint64_t n_, pos_ = 0;
};

template <class T>
T load(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

}  // namespace

const TensorView* WeightsFile::find(std::string_view name) const {
  const auto it = index_.find(name);
  return it == index_.end() ? nullptr : &tensors_[it->second];
}

Status WeightsFile::open(const std::string& path, WeightsFile* out) {
  WeightsFile w;
  SURE_RETURN_IF_ERROR(MappedFile::open(path, &w.map_));
  const uint8_t* base = w.map_.data();
  const uint64_t size = w.map_.size();
  const char* p = path.c_str();
  const auto err = [p](const std::string& what) {
    return Status::Error(strformat("%s: %s", p, what.c_str()));
  };

  if (size < surew::kHeaderBytes)
    return err(strformat("too small for a .surew header (%llu bytes)", (unsigned long long)size));
  if (std::memcmp(base, surew::kMagic, 8) != 0) return err("bad magic: not a .surew weights file");
  w.version_ = load<uint32_t>(base + surew::kOffVersion);
  if (w.version_ != surew::kVersion && w.version_ != surew::kVersionNoChecksums)
    return err(strformat("unsupported .surew version %u (this build reads versions %u and %u)", w.version_,
                         surew::kVersionNoChecksums, surew::kVersion));
  if (load<uint32_t>(base + surew::kOffHeaderBytes) != surew::kHeaderBytes)
    return err("bad header size field");
  const uint64_t file_bytes = load<uint64_t>(base + surew::kOffFileBytes);
  if (file_bytes != size)
    return err(strformat("file is %llu bytes but its header says %llu (truncated or padded)",
                         (unsigned long long)size, (unsigned long long)file_bytes));
  const uint64_t arch_off = load<uint64_t>(base + surew::kOffArchOffset);
  const uint64_t arch_len = load<uint64_t>(base + surew::kOffArchBytes);
  const uint64_t table_off = load<uint64_t>(base + surew::kOffTableOffset);
  const uint64_t table_len = load<uint64_t>(base + surew::kOffTableBytes);
  const uint32_t count = load<uint32_t>(base + surew::kOffTensorCount);
  if (arch_off != surew::kHeaderBytes || arch_len > surew::kMaxArchBytes ||
      table_off != arch_off + arch_len || table_len > size - std::min(size, table_off) || table_off > size)
    return err("architecture/table ranges are outside the file");
  if (count > surew::kMaxTensors) return err(strformat("tensor count %u is too large", count));

  Arch arch;
  const Status as =
      arch_from_json(std::string_view(reinterpret_cast<const char*>(base + arch_off), arch_len), &arch);
  if (!as.ok()) return err("architecture: " + as.message());
  arch.given.clear();
  if (const Status vs = validate_arch(arch); !vs.ok()) return err(vs.message());
  if (const Status ts = w.parse_table(table_off, table_len, count); !ts.ok()) return err(ts.message());

  std::vector<TensorSpec> have;
  have.reserve(w.tensors_.size());
  for (const auto& t : w.tensors_) have.push_back({t.name, t.shape});
  const Status ts = check_tensor_set(arch, have);
  if (!ts.ok()) return err(ts.message());
  if (w.version_ >= 2) {  // last, so that a structural error is named as such
    const uint32_t stored = load<uint32_t>(base + surew::kOffHeaderCrc);
    const uint8_t zero[4] = {};
    uint32_t crc = crc32(base, surew::kOffHeaderCrc);
    crc = crc32(zero, 4, crc);
    crc = crc32(base + surew::kHeaderBytes, table_off + table_len - surew::kHeaderBytes, crc);
    if (crc != stored)
      return err(strformat("header checksum mismatch (stored %08x, computed %08x): the file is corrupt",
                           stored, crc));
  }
  w.arch_ = std::move(arch);
  *out = std::move(w);
  return Status::Ok();
}

// The tensor table: entries in order, each blob aligned, inside the data area, after the previous one.
Status WeightsFile::parse_table(uint64_t table_off, uint64_t table_len, uint32_t count) {
  const uint8_t* base = map_.data();
  const uint64_t size = map_.size();
  const uint64_t data_start = surew::align_up(table_off + table_len);
  Cursor c(base + table_off, table_len);
  uint64_t prev_end = data_start;
  tensors_.reserve(count);
  for (uint32_t i = 0; i < count; ++i) {
    uint16_t name_len;
    if (!c.get(&name_len) || name_len == 0 || name_len > surew::kMaxNameBytes)
      return Status::Error(strformat("tensor table entry %u: bad name length", i));
    TensorView t;
    t.name.resize(name_len);
    uint8_t dtype, ndim;
    if (!c.read(t.name.data(), name_len) || !c.get(&dtype) || !c.get(&ndim))
      return Status::Error(strformat("tensor table entry %u is truncated", i));
    const char* tn = t.name.c_str();
    if (!dtype_valid(dtype)) return Status::Error(strformat("tensor %s: unknown dtype code %u", tn, dtype));
    if (ndim > surew::kMaxRank) return Status::Error(strformat("tensor %s: rank %u is too large", tn, ndim));
    t.dtype = static_cast<DType>(dtype);
    int64_t n = 1;
    for (uint8_t d = 0; d < ndim; ++d) {
      int64_t dim;
      if (!c.get(&dim)) return Status::Error(strformat("tensor %s: table entry is truncated", tn));
      if (dim < 0 || dim > (int64_t{1} << 40) || (dim > 0 && n > (int64_t{1} << 61) / dim))
        return Status::Error(strformat("tensor %s: dimension %lld is out of range", tn, (long long)dim));
      n *= dim;
      t.shape.push_back(dim);
    }
    uint64_t off, nbytes;
    if (!c.get(&off) || !c.get(&nbytes) || (version_ >= 2 && !c.get(&t.crc)))
      return Status::Error(strformat("tensor %s: table entry is truncated", tn));
    if (t.dtype == DType::q8 && ndim < 2)
      return Status::Error(strformat("tensor %s: q8 needs rank >= 2, not %u", tn, ndim));
    if (nbytes != static_cast<uint64_t>(tensor_nbytes(t.dtype, t.shape)))
      return Status::Error(strformat("tensor %s: %llu data bytes for %lld %s elements (%lld expected)", tn,
                                     (unsigned long long)nbytes, (long long)n, dtype_name(t.dtype),
                                     (long long)tensor_nbytes(t.dtype, t.shape)));
    if (off % surew::kAlign != 0)
      return Status::Error(
          strformat("tensor %s: data offset %llu is not 64-byte aligned", tn, (unsigned long long)off));
    if (off < prev_end || off > size || nbytes > size - off)
      return Status::Error(
          strformat("tensor %s: data [%llu, +%llu) is outside the data area or overlaps the previous tensor",
                    tn, (unsigned long long)off, (unsigned long long)nbytes));
    prev_end = off + nbytes;
    t.data = base + off;
    tensors_.push_back(std::move(t));
  }
  if (!c.done()) return Status::Error("tensor table has trailing bytes");
  if (surew::align_up(prev_end) != size && count > 0)
    return Status::Error("data does not end at the file end (extra bytes after the last tensor)");
  for (size_t i = 0; i < tensors_.size(); ++i)
    if (!index_.emplace(tensors_[i].name, i).second)
      return Status::Error("duplicate tensor " + tensors_[i].name);
  return Status::Ok();
}

std::string WeightsFile::warning() const {
  if (version_ >= 2) return "";
  return path() +
         ": .surew version 1 has no checksums (corruption goes undetected); re-create it with surew "
         "convert or surew random";
}

Status WeightsFile::check(const TensorView& t) const {
  checked_.resize(tensors_.size(), false);
  checked_[static_cast<size_t>(&t - tensors_.data())] = true;
  if (version_ >= 2 && crc32(t.data, static_cast<size_t>(t.nbytes())) != t.crc)
    return Status::Error(strformat("tensor %s: checksum mismatch: the file is corrupt", t.name.c_str()));
  return Status::Ok();
}

Status WeightsFile::check_rest() const {
  checked_.resize(tensors_.size(), false);
  for (size_t i = 0; i < tensors_.size(); ++i)
    if (!checked_[i])
      if (Status st = check(tensors_[i]); !st.ok()) return Status::Error(path() + ": " + st.message());
  return Status::Ok();
}

Status WeightsFile::verify_data() const {
  for (const TensorView& t : tensors_)
    if (Status st = check(t); !st.ok()) return Status::Error(path() + ": " + st.message());
  return Status::Ok();
}

std::vector<float> to_f32(const TensorView& t) {
  std::vector<float> v(static_cast<size_t>(t.numel()));
  if (t.dtype == DType::q8)
    q8_to_f32(t.data, q8_layout(t.shape), v.data());
  else
    convert_to_f32(t.dtype, t.data, t.numel(), v.data());
  return v;
}

}  // namespace sure
