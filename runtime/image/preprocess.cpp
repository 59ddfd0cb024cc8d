#include "runtime/image/preprocess.h"

#include <cmath>
#include <cstring>

#include "kernels/resample/resample.h"

namespace sure {
namespace {

// Python 3 round(): nearest, ties to even.
double round_half_even(double v) {
  const double r = std::floor(v);
  const double d = v - r;
  if (d > 0.5) return r + 1.0;
  if (d < 0.5) return r;
  return std::fmod(r, 2.0) == 0.0 ? r : r + 1.0;
}

}  // namespace

Status crop_mode_size(int src_w, int src_h, const PreprocessOptions& opt, int* out_w, int* resized_h,
                      int* out_h) {
  if (src_w <= 0 || src_h <= 0) return Status::Error(strformat("empty image (%dx%d)", src_w, src_h));
  if (opt.patch_size <= 0 || opt.width <= 0 || opt.width % opt.patch_size != 0)
    return Status::Error(strformat("input width %d is not a positive multiple of the patch size %d",
                                   opt.width, opt.patch_size));
  const double p = opt.patch_size;
  // load_fn.py: round(height * (new_width / width) / patch_size) * patch_size, in Python (double) arithmetic.
  const double rh = round_half_even(double(src_h) * (double(opt.width) / double(src_w)) / p) * p;
  if (rh < p || rh > 65536.0)
    return Status::Error(
        strformat("a %dx%d image gives a model input height of %.0f at width %d (needs >= %d)", src_w, src_h,
                  rh, opt.width, opt.patch_size));
  *out_w = opt.width;
  *resized_h = int(rh);
  *out_h = *resized_h > opt.width ? opt.width : *resized_h;
  return Status::Ok();
}

void resize_pillow_bicubic(const ImageU8& in, int ow, int oh, ImageU8* out) {
  ImageU8 r;
  r.width = ow;
  r.height = oh;
  r.rgb.resize(size_t(ow) * oh * 3);
  if (ow == in.width && oh == in.height) {
    r.rgb = in.rgb;  // Pillow returns a copy for an unchanged size
  } else {
    kernels::resize_bicubic_pillow_u8(in.rgb.data(), in.width, in.height, 3, r.rgb.data(), ow, oh);
  }
  *out = std::move(r);
}

Status preprocess_crop(const ImageU8& in, const PreprocessOptions& opt, ImageU8* out) {
  int ow = 0, rh = 0, oh = 0;
  SURE_RETURN_IF_ERROR(crop_mode_size(in.width, in.height, opt, &ow, &rh, &oh));
  ImageU8 resized;
  resize_pillow_bicubic(in, ow, rh, &resized);
  if (rh > oh) {  // centre crop rows [(rh − W) // 2, +W)
    const int start = (rh - oh) / 2;
    ImageU8 c;
    c.width = ow;
    c.height = oh;
    c.rgb.assign(resized.rgb.begin() + int64_t(start) * ow * 3,
                 resized.rgb.begin() + int64_t(start + oh) * ow * 3);
    resized = std::move(c);
  }
  *out = std::move(resized);
  return Status::Ok();
}

void to_unit_float(const ImageU8& img, float* chw) {
  const int64_t n = int64_t(img.width) * img.height;
  for (int c = 0; c < 3; ++c)
    for (int64_t i = 0; i < n; ++i) chw[c * n + i] = float(img.rgb[i * 3 + c]) / 255.0f;
}

void to_model_input(const ImageU8& img, float* chw) {
  static const float kMean[3] = {0.485f, 0.456f, 0.406f};
  static const float kStd[3] = {0.229f, 0.224f, 0.225f};
  const int64_t n = int64_t(img.width) * img.height;
  for (int c = 0; c < 3; ++c) {
    for (int64_t i = 0; i < n; ++i) {
      const float unit = float(img.rgb[i * 3 + c]) / 255.0f;  // ToTensor
      chw[c * n + i] = (unit - kMean[c]) / kStd[c];           // AggregatorBase._embed_images
    }
  }
}

Status StreamPreprocessor::process(const ImageU8& in, std::string_view name, ImageU8* out) {
  if (!started()) {
    int rh = 0;
    Status st = crop_mode_size(in.width, in.height, opt_, &out_w_, &rh, &out_h_);
    if (!st.ok())
      return Status::Error(
          strformat("image '%.*s': %s", int(name.size()), name.data(), st.message().c_str()));
    src_w_ = in.width;
    src_h_ = in.height;
    first_name_ = std::string(name);
    return preprocess_crop(in, opt_, out);
  }
  if (in.width == src_w_ && in.height == src_h_) return preprocess_crop(in, opt_, out);
  if (!opt_.allow_resize) {
    return Status::Error(
        strformat("image '%.*s' is %dx%d but the stream started with '%s' at %dx%d (all frames must have one "
                  "size unless "
                  "resizing is asked for)",
                  int(name.size()), name.data(), in.width, in.height, first_name_.c_str(), src_w_, src_h_));
  }
  int ow = 0, rh = 0, oh = 0;
  Status st = crop_mode_size(in.width, in.height, opt_, &ow, &rh, &oh);
  if (st.ok() && ow == out_w_ && oh == out_h_) return preprocess_crop(in, opt_, out);
  resize_pillow_bicubic(in, out_w_, out_h_, out);  // straight to the stream's size
  return Status::Ok();
}

Status StreamPreprocessor::load_and_process(const std::string& path, ImageU8* out) {
  ImageU8 img;
  SURE_RETURN_IF_ERROR(load_image(path, &img));
  return process(img, path, out);
}

}  // namespace sure
