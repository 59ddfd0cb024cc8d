#include "tests/runtime/golden_tiny.h"

#include <sstream>

#include "weights_tools/convert.h"

namespace sure::test {

Status convert_golden(const std::string& in, const JsonValue& model, const std::string& out,
                      const std::string& merge, int sigma_heads, DType dtype) {
  auto num = [&](const JsonValue* obj, const char* key) -> int64_t {
    const JsonValue* v = obj ? obj->find(key) : nullptr;
    return v && v->is_int() ? v->as_int() : -1;
  };
  const JsonValue* sel = model.find("selected_idx");
  const JsonValue* dino = model.find("dino");
  const JsonValue* cam = model.find("camera_head");
  if (!sel || !sel->is_array() || num(&model, "num_heads") < 1 || num(dino, "num_heads") < 1 ||
      num(cam, "num_heads") < 1 || num(cam, "num_iterations") < 1)
    return Status::Error("config.json: model.selected_idx / num_heads / dino / camera_head missing");
  std::ostringstream a;
  a << "{\"selected_layers\":[";
  for (size_t i = 0; i < sel->items().size(); ++i) a << (i ? "," : "") << sel->items()[i].as_int();
  a << "],\"num_heads\":" << num(&model, "num_heads") << ",\"dino\":{\"num_heads\":" << num(dino, "num_heads")
    << "},\"camera_head\":{\"num_heads\":" << num(cam, "num_heads")
    << ",\"iterations\":" << num(cam, "num_iterations") << "}";
  if (!merge.empty()) a << ",\"sigma_head\":{\"num_heads\":" << sigma_heads << "}";
  a << "}";
  const std::string arch_path = out + ".arch.json";
  {
    std::ofstream f(arch_path, std::ios::trunc);
    f << a.str();
    if (!f) return Status::Error("cannot write " + arch_path);
  }
  wt::ConvertOptions o;
  o.arch_json_path = arch_path;
  o.merge_path = merge;
  o.dtype = dtype;
  return wt::convert_checkpoint(in, out, o);
}

}  // namespace sure::test
