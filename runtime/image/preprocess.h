// The official input preprocessing, crop mode (lingbot_map/utils/load_fn.py, load_and_preprocess_images with
// mode="crop", as demo.py calls it; spec §5):
//   new_w = W (default 518); new_h = round_half_even(h · (W / w) / 14) · 14 (Python float arithmetic);
//   Pillow resize((new_w, new_h), BICUBIC) on 8-bit pixels (bit-exact: kernels::resize_bicubic_pillow_u8);
//   if new_h > W: keep rows [(new_h − W) / 2, +W) (centre crop);
//   ToTensor (x / 255) and the model's ImageNet normalisation (x − mean) / std, all in fp32.
//
// One stream has one input size: StreamPreprocessor fixes it from the first frame, and a later frame whose
// source size differs is an error naming the frame, unless resizing was asked for, in which case that frame
// is resized (Pillow bicubic, no crop) straight to the stream's model size.
#pragma once

#include <string>
#include <string_view>

#include "runtime/format/status.h"
#include "runtime/image/image.h"

namespace sure {

struct PreprocessOptions {
  int width = 518;  // target width W (crop mode), a multiple of patch_size
  int patch_size = 14;
  bool allow_resize = false;  // StreamPreprocessor: frames of other sizes are resized instead of rejected
};

// Model-input size for a source of src_w × src_h: *resized_h is Pillow's resize height, *out_h the height
// after the centre crop (min(resized_h, W)). Errors for empty sources or a resulting height below one patch.
Status crop_mode_size(int src_w, int src_h, const PreprocessOptions& opt, int* out_w, int* resized_h,
                      int* out_h);

// Resize + centre crop, 8-bit (what the official loader's tensor holds, times 255).
Status preprocess_crop(const ImageU8& in, const PreprocessOptions& opt, ImageU8* out);

// Pillow bicubic resize to exactly ow × oh (no crop).
void resize_pillow_bicubic(const ImageU8& in, int ow, int oh, ImageU8* out);

// Model input: [3, H, W] planar fp32, (u8 / 255 − mean_c) / std_c with the ImageNet mean (0.485, 0.456,
// 0.406) and std (0.229, 0.224, 0.225), evaluated in fp32 exactly as ToTensor followed by the model's
// normalisation.
void to_model_input(const ImageU8& img, float* chw);
// Without the normalisation: [3, H, W] planar u8 / 255 (the official loader's output tensor).
void to_unit_float(const ImageU8& img, float* chw);

// Fixes the model size from the first frame; checks (or, with allow_resize, adapts) every later frame.
class StreamPreprocessor {
 public:
  explicit StreamPreprocessor(PreprocessOptions opt = {}) : opt_(opt) {}
  // `name` (file name) is used in error messages.
  Status process(const ImageU8& in, std::string_view name, ImageU8* out);
  Status load_and_process(const std::string& path, ImageU8* out);
  bool started() const { return src_w_ > 0; }
  int width() const { return out_w_; }
  int height() const { return out_h_; }

 private:
  PreprocessOptions opt_;
  int src_w_ = 0, src_h_ = 0, out_w_ = 0, out_h_ = 0;
  std::string first_name_;
};

}  // namespace sure
