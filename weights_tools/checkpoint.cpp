#include "weights_tools/checkpoint.h"

#include <cstring>

namespace sure::wt {

int64_t SourceTensor::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

bool SourceTensor::contiguous() const {
  int64_t expect = 1;
  for (size_t d = shape.size(); d-- > 0;) {
    if (shape[d] != 1 && strides[d] != expect) return false;
    expect *= shape[d];
  }
  return true;
}

Status read_checkpoint_memory(const uint8_t* data, uint64_t size, std::vector<SourceTensor>* out,
                              CheckpointFormat* format) {
  if (size >= 4 && std::memcmp(data, "PK\x03\x04", 4) == 0) {
    if (format) *format = CheckpointFormat::torch_zip;
    return read_torch_zip(data, size, out);
  }
  if (size >= 9 && data[8] == '{') {
    if (format) *format = CheckpointFormat::safetensors;
    return read_safetensors(data, size, out);
  }
  return Status::Error("unknown checkpoint format: neither a PyTorch zip (.pt) nor a safetensors file");
}

Status read_checkpoint(const std::string& path, Checkpoint* out) {
  Checkpoint c;
  SURE_RETURN_IF_ERROR(MappedFile::open(path, &c.file));
  const Status st = read_checkpoint_memory(c.file.data(), c.file.size(), &c.tensors, &c.format);
  if (!st.ok()) return Status::Error(path + ": " + st.message());
  *out = std::move(c);
  return Status::Ok();
}

void gather(const SourceTensor& t, void* dst) {
  const size_t es = static_cast<size_t>(dtype_size(t.dtype));
  const int64_t n = t.numel();
  if (n == 0) return;
  auto* o = static_cast<uint8_t*>(dst);
  if (t.contiguous()) {
    std::memcpy(o, t.data + static_cast<size_t>(t.offset) * es, static_cast<size_t>(n) * es);
    return;
  }
  // Odometer over all dimensions but the last; the last is copied element by element.
  const size_t rank = t.shape.size();
  std::vector<int64_t> idx(rank, 0);
  const int64_t inner = t.shape[rank - 1], inner_stride = t.strides[rank - 1];
  for (int64_t done = 0; done < n; done += inner) {
    int64_t off = t.offset;
    for (size_t d = 0; d + 1 < rank; ++d) off += idx[d] * t.strides[d];
    for (int64_t i = 0; i < inner; ++i, o += es)
      std::memcpy(o, t.data + static_cast<size_t>(off + i * inner_stride) * es, es);
    for (size_t d = rank - 1; d-- > 0;) {
      if (++idx[d] < t.shape[d]) break;
      idx[d] = 0;
    }
  }
}

}  // namespace sure::wt
