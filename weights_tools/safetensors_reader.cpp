// safetensors: u64 header length, JSON header {name: {dtype, shape, data_offsets}, __metadata__?}, raw data.
#include <algorithm>
#include <cstring>
#include <unordered_set>

#include "runtime/format/json.h"
#include "weights_tools/checkpoint.h"

namespace sure::wt {
namespace {

// The official model's header is ~150 KB; 16 MiB is ~100 000 tensors (and the JSON reader's value budget,
// 2^19 values, bounds the memory of whatever a header holds).
constexpr uint64_t kMaxHeaderBytes = 16ull << 20;

Status bad(const std::string& what) {
  return Status::Error("safetensors: " + what);
}

// As the reference implementation: the tensors' byte ranges, sorted, tile the data section exactly (no
// overlap, no gap, no trailing bytes).
Status check_coverage(const std::vector<SourceTensor>& tensors, const uint8_t* base, uint64_t data_bytes) {
  std::vector<std::pair<uint64_t, uint64_t>> ranges;  // [begin, end)
  for (const SourceTensor& t : tensors) {
    const uint64_t b = static_cast<uint64_t>(t.data - base);
    ranges.emplace_back(b, b + static_cast<uint64_t>(t.storage_numel) * dtype_size(t.dtype));
  }
  std::sort(ranges.begin(), ranges.end());
  uint64_t end = 0;
  for (const auto& [b, e] : ranges) {
    if (b != end)
      return bad(strformat("data_offsets %s at byte %llu of the data section",
                           b < end ? "overlap" : "leave a gap",
                           static_cast<unsigned long long>(std::min(b, end))));
    end = e;
  }
  if (end != data_bytes)
    return bad(strformat("%llu bytes after the last tensor (the data section is %llu bytes)",
                         static_cast<unsigned long long>(data_bytes - end),
                         static_cast<unsigned long long>(data_bytes)));
  return Status::Ok();
}

}  // namespace

Status read_safetensors(const uint8_t* data, uint64_t size, std::vector<SourceTensor>* out) {
  if (size < 8) return bad("file is shorter than its 8-byte header length");
  uint64_t hlen;
  std::memcpy(&hlen, data, 8);
  if (hlen > kMaxHeaderBytes)
    return bad(strformat("header length %llu exceeds the %llu-byte (16 MiB) header limit",
                         static_cast<unsigned long long>(hlen),
                         static_cast<unsigned long long>(kMaxHeaderBytes)));
  if (hlen > size - 8)
    return bad(strformat("header length %llu does not fit the %llu-byte file",
                         static_cast<unsigned long long>(hlen), static_cast<unsigned long long>(size)));
  JsonValue root;
  SURE_RETURN_IF_ERROR(json_parse(std::string_view(reinterpret_cast<const char*>(data + 8), hlen), &root));
  if (!root.is_object()) return bad("header is not a JSON object");
  const uint8_t* base = data + 8 + hlen;
  const uint64_t data_bytes = size - 8 - hlen;
  std::vector<SourceTensor> tensors;
  for (const auto& [name, v] : root.members()) {
    if (name == "__metadata__") {
      if (!v.is_object()) return bad("__metadata__ is not an object");
      continue;
    }
    const std::string quoted = printable(name);  // names and fields in messages: their bytes escaped
    const char* n = quoted.c_str();
    if (!v.is_object()) return bad(strformat("entry %s is not an object", n));
    for (const auto& [k, x] : v.members())
      if (k != "dtype" && k != "shape" && k != "data_offsets")
        return bad(strformat("tensor %s: unknown field %s", n, printable(k).c_str()));
    const JsonValue* dt = v.find("dtype");
    const JsonValue* shape = v.find("shape");
    const JsonValue* offs = v.find("data_offsets");
    if (!dt || !dt->is_string() || !shape || !shape->is_array() || !offs || !offs->is_array() ||
        offs->items().size() != 2)
      return bad(strformat("tensor %s: needs dtype, shape and data_offsets [begin, end]", n));
    SourceTensor t;
    t.name = name;
    if (dt->as_string() == "F32")
      t.dtype = DType::f32;
    else if (dt->as_string() == "BF16")
      t.dtype = DType::bf16;
    else if (dt->as_string() == "F16")
      t.dtype = DType::f16;
    else
      return bad(strformat("tensor %s: dtype \"%s\" is not supported (F32, BF16, F16)", n,
                           printable(dt->as_string()).c_str()));
    if (shape->items().size() > 8) return bad(strformat("tensor %s: rank too large", n));
    int64_t count = 1;
    for (const auto& d : shape->items()) {
      if (!d.is_int() || d.as_int() < 0 || d.as_int() > (int64_t{1} << 40) ||
          (d.as_int() > 0 && count > (int64_t{1} << 40) / d.as_int()))
        return bad(strformat("tensor %s: bad or overflowing shape", n));
      count *= d.as_int();
      t.shape.push_back(d.as_int());
    }
    const JsonValue &b = offs->items()[0], &e = offs->items()[1];
    if (!b.is_int() || !e.is_int() || b.as_int() < 0 || e.as_int() < b.as_int() ||
        static_cast<uint64_t>(e.as_int()) > data_bytes)
      return bad(strformat("tensor %s: data_offsets are outside the %llu-byte data section", n,
                           static_cast<unsigned long long>(data_bytes)));
    if (e.as_int() - b.as_int() != count * dtype_size(t.dtype))
      return bad(strformat("tensor %s: %lld data bytes for shape with %lld %s elements", n,
                           static_cast<long long>(e.as_int() - b.as_int()), static_cast<long long>(count),
                           dtype_name(t.dtype)));
    t.strides.assign(t.shape.size(), 1);
    for (size_t d = t.shape.size(); d-- > 1;) t.strides[d - 1] = t.strides[d] * t.shape[d];
    t.data = base + b.as_int();
    t.storage_numel = count;
    tensors.push_back(std::move(t));
  }
  SURE_RETURN_IF_ERROR(check_coverage(tensors, base, data_bytes));
  *out = std::move(tensors);
  return Status::Ok();
}

}  // namespace sure::wt
