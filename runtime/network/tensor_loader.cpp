#include "runtime/network/tensor_loader.h"

#include "runtime/format/weights_file.h"

namespace sure {

using kernels::WType;

Status TensorLoader::view(const std::string& name, const TensorView** out) const {
  const TensorSpec* spec = table_.find(name);
  if (!spec)
    return Status::Error(strformat("weights: tensor %s is not part of the architecture", name.c_str()));
  const TensorView* t = source_.find(name);
  if (!t) return Status::Error(strformat("weights: tensor %s is missing", name.c_str()));
  if (t->shape != spec->shape)
    return Status::Error(strformat("weights: tensor %s has shape %s, expected %s", name.c_str(),
                                   shape_str(t->shape).c_str(), shape_str(spec->shape).c_str()));
  if (source_.check) SURE_RETURN_IF_ERROR(source_.check(*t));
  *out = t;
  return Status::Ok();
}

void TensorLoader::release(const TensorView& t) const {
  if (source_.release) source_.release(t);
}

Status TensorLoader::vec(const std::string& name, std::vector<float>* out, std::vector<int64_t>* shape) {
  const TensorView* t = nullptr;
  SURE_RETURN_IF_ERROR(view(name, &t));
  *out = to_f32(*t);
  if (shape) *shape = t->shape;
  release(*t);
  bytes_ += static_cast<int64_t>(out->size()) * 4;
  return Status::Ok();
}

Status TensorLoader::linear(const std::string& prefix, WType type, LinearW* l) {
  const TensorView* w = nullptr;
  SURE_RETURN_IF_ERROR(view(prefix + ".weight", &w));
  const int out = static_cast<int>(w->shape[0]);
  const int in = static_cast<int>(numel(w->shape) / out);
  if (type == WType::bf16 && w->dtype == DType::bf16) {
    l->w = kernels::PackedMatrix::pack_bf16(static_cast<const uint16_t*>(w->data), in, out, in);
  } else if (type == WType::q8 && w->dtype == DType::q8) {  // the file's blocks as they are
    const Q8Layout q = q8_layout(w->shape);
    const auto* plane = static_cast<const int8_t*>(w->data);
    l->w = kernels::PackedMatrix::pack_q8(plane, q.row_stride(),
                                          reinterpret_cast<const float*>(plane + q.plane_bytes()), out, in);
  } else {
    const std::vector<float> f = to_f32(*w);
    l->w = kernels::PackedMatrix::pack(f.data(), in, out, in, type);
  }
  release(*w);
  bytes_ += l->w.bytes();
  l->in = in;
  l->out = out;
  return vec(prefix + ".bias", &l->b);
}

Status TensorLoader::norm(const std::string& prefix, float eps, LayerNormW* n) {
  n->eps = eps;
  SURE_RETURN_IF_ERROR(vec(prefix + ".weight", &n->w));
  return vec(prefix + ".bias", &n->b);
}

Status TensorLoader::conv(const std::string& prefix, int stride, int pad, WType type, kernels::Conv2d* out) {
  std::vector<float> w, b;
  std::vector<int64_t> s;
  SURE_RETURN_IF_ERROR(vec(prefix + ".weight", &w, &s));
  const bool has_bias = table_.find(prefix + ".bias") != nullptr;
  if (has_bias) SURE_RETURN_IF_ERROR(vec(prefix + ".bias", &b));
  *out = kernels::pack_conv2d(w.data(), has_bias ? b.data() : nullptr, int(s[0]), int(s[1]), int(s[2]),
                              int(s[3]), stride, pad, type);
  return Status::Ok();
}

Status TensorLoader::conv_transpose(const std::string& prefix, WType type, kernels::ConvTranspose2d* out) {
  std::vector<float> w, b;
  std::vector<int64_t> s;
  SURE_RETURN_IF_ERROR(vec(prefix + ".weight", &w, &s));
  SURE_RETURN_IF_ERROR(vec(prefix + ".bias", &b));
  *out = kernels::pack_conv_transpose2d(w.data(), b.data(), int(s[0]), int(s[1]), int(s[2]), type);
  return Status::Ok();
}

}  // namespace sure
