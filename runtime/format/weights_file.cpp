#include "runtime/format/weights_file.h"

#include <cstring>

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
  const uint32_t version = load<uint32_t>(base + surew::kOffVersion);
  if (version != surew::kVersion)
    return err(
        strformat("unsupported .surew version %u (this build reads version %u)", version, surew::kVersion));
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

  const uint64_t data_start = surew::align_up(table_off + table_len);
  Cursor c(base + table_off, table_len);
  uint64_t prev_end = data_start;
  w.tensors_.reserve(count);
  for (uint32_t i = 0; i < count; ++i) {
    uint16_t name_len;
    if (!c.get(&name_len) || name_len == 0 || name_len > surew::kMaxNameBytes)
      return err(strformat("tensor table entry %u: bad name length", i));
    TensorView t;
    t.name.resize(name_len);
    uint8_t dtype, ndim;
    if (!c.read(t.name.data(), name_len) || !c.get(&dtype) || !c.get(&ndim))
      return err(strformat("tensor table entry %u is truncated", i));
    const char* tn = t.name.c_str();
    if (!dtype_valid(dtype)) return err(strformat("tensor %s: unknown dtype code %u", tn, dtype));
    if (ndim > surew::kMaxRank) return err(strformat("tensor %s: rank %u is too large", tn, ndim));
    t.dtype = static_cast<DType>(dtype);
    int64_t n = 1;
    for (uint8_t d = 0; d < ndim; ++d) {
      int64_t dim;
      if (!c.get(&dim)) return err(strformat("tensor %s: table entry is truncated", tn));
      if (dim < 0 || dim > (int64_t{1} << 40) || (dim > 0 && n > (int64_t{1} << 61) / dim))
        return err(strformat("tensor %s: dimension %lld is out of range", tn, (long long)dim));
      n *= dim;
      t.shape.push_back(dim);
    }
    uint64_t off, nbytes;
    if (!c.get(&off) || !c.get(&nbytes)) return err(strformat("tensor %s: table entry is truncated", tn));
    if (nbytes != static_cast<uint64_t>(n) * dtype_size(t.dtype))
      return err(strformat("tensor %s: %llu data bytes for %lld %s elements", tn, (unsigned long long)nbytes,
                           (long long)n, dtype_name(t.dtype)));
    if (off % surew::kAlign != 0)
      return err(
          strformat("tensor %s: data offset %llu is not 64-byte aligned", tn, (unsigned long long)off));
    if (off < prev_end || off > size || nbytes > size - off)
      return err(
          strformat("tensor %s: data [%llu, +%llu) is outside the data area or overlaps the previous tensor",
                    tn, (unsigned long long)off, (unsigned long long)nbytes));
    prev_end = off + nbytes;
    t.data = base + off;
    w.tensors_.push_back(std::move(t));
  }
  if (!c.done()) return err("tensor table has trailing bytes");
  if (surew::align_up(prev_end) != size && count > 0)
    return err("data does not end at the file end (extra bytes after the last tensor)");

  for (size_t i = 0; i < w.tensors_.size(); ++i)
    if (!w.index_.emplace(w.tensors_[i].name, i).second) return err("duplicate tensor " + w.tensors_[i].name);
  std::vector<TensorSpec> have;
  have.reserve(w.tensors_.size());
  for (const auto& t : w.tensors_) have.push_back({t.name, t.shape});
  const Status ts = check_tensor_set(arch, have);
  if (!ts.ok()) return err(ts.message());
  w.arch_ = std::move(arch);
  *out = std::move(w);
  return Status::Ok();
}

std::vector<float> to_f32(const TensorView& t) {
  std::vector<float> v(static_cast<size_t>(t.numel()));
  convert_to_f32(t.dtype, t.data, t.numel(), v.data());
  return v;
}

}  // namespace sure
