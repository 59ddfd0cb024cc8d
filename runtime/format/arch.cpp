// Arch defaults, validation and the JSON form.
#include "runtime/format/arch.h"

#include "runtime/format/json.h"

namespace sure {
namespace {

constexpr int kMaxDim = 1 << 16;
constexpr int kMaxDepth = 512;

// Reads the members of one JSON object onto fields; prefix "" or "dino." etc. for the given-set.
class ObjectReader {
 public:
  ObjectReader(const JsonValue& obj, std::string prefix, std::set<std::string>* given)
      : obj_(obj), prefix_(std::move(prefix)), given_(given) {}

  Status integer(const char* key, int* field) {
    const JsonValue* v = obj_.find(key);
    if (!v) return Status::Ok();
    if (!v->is_int() || v->as_int() < 0 || v->as_int() > (int64_t{1} << 30))
      return Status::Error(
          strformat("arch JSON: \"%s%s\" must be a non-negative integer", prefix_.c_str(), key));
    *field = static_cast<int>(v->as_int());
    given_->insert(prefix_ + key);
    return Status::Ok();
  }

  Status boolean(const char* key, bool* field) {
    const JsonValue* v = obj_.find(key);
    if (!v) return Status::Ok();
    if (!v->is_bool())
      return Status::Error(strformat("arch JSON: \"%s%s\" must be true or false", prefix_.c_str(), key));
    *field = v->as_bool();
    given_->insert(prefix_ + key);
    return Status::Ok();
  }

  Status int_list(const char* key, std::vector<int>* field, size_t exact_count) {
    const JsonValue* v = obj_.find(key);
    if (!v) return Status::Ok();
    const auto bad = [&] {
      return Status::Error(strformat("arch JSON: \"%s%s\" must be a list of %zu non-negative integers",
                                     prefix_.c_str(), key, exact_count));
    };
    if (!v->is_array() || v->items().size() != exact_count) return bad();
    std::vector<int> out;
    for (const auto& it : v->items()) {
      if (!it.is_int() || it.as_int() < 0 || it.as_int() > (int64_t{1} << 30)) return bad();
      out.push_back(static_cast<int>(it.as_int()));
    }
    *field = out;
    given_->insert(prefix_ + key);
    return Status::Ok();
  }

  Status int4(const char* key, std::array<int, 4>* field) {
    std::vector<int> v;
    SURE_RETURN_IF_ERROR(int_list(key, &v, 4));
    if (!v.empty()) std::copy(v.begin(), v.end(), field->begin());
    return Status::Ok();
  }

  // Every member must be one of the known keys.
  Status only(std::initializer_list<const char*> keys) const {
    for (const auto& [k, v] : obj_.members()) {
      bool known = false;
      for (const char* key : keys) known |= (k == key);
      if (!known)
        return Status::Error(strformat("arch JSON: unknown key \"%s%s\"", prefix_.c_str(), k.c_str()));
    }
    return Status::Ok();
  }

 private:
  const JsonValue& obj_;
  std::string prefix_;
  std::set<std::string>* given_;
};

Status sub_object(const JsonValue& root, const char* key, const JsonValue** out) {
  *out = root.find(key);
  if (*out && !(*out)->is_object())
    return Status::Error(strformat("arch JSON: \"%s\" must be an object", key));
  return Status::Ok();
}

std::string ints(const int* v, size_t n) {
  std::string s = "[";
  for (size_t i = 0; i < n; ++i) s += (i ? "," : "") + std::to_string(v[i]);
  return s + "]";
}

Status positive(const char* name, int v, int max = kMaxDim) {
  if (v < 1 || v > max) return Status::Error(strformat("arch: %s = %d is outside [1, %d]", name, v, max));
  return Status::Ok();
}

Status divisible(const char* dim_name, int dim, const char* heads_name, int heads) {
  if (dim % heads != 0)
    return Status::Error(
        strformat("arch: %s = %d is not divisible by %s = %d", dim_name, dim, heads_name, heads));
  return Status::Ok();
}

}  // namespace

Status validate_arch(const Arch& a) {
  SURE_RETURN_IF_ERROR(positive("embed_dim", a.embed_dim));
  SURE_RETURN_IF_ERROR(positive("num_heads", a.num_heads));
  SURE_RETURN_IF_ERROR(positive("depth", a.depth, kMaxDepth));
  SURE_RETURN_IF_ERROR(positive("mlp_hidden", a.mlp_hidden, 1 << 20));
  SURE_RETURN_IF_ERROR(positive("patch_size", a.patch_size, 1024));
  SURE_RETURN_IF_ERROR(positive("img_size", a.img_size, 1 << 20));
  SURE_RETURN_IF_ERROR(divisible("embed_dim", a.embed_dim, "num_heads", a.num_heads));
  if (a.head_dim() != 64)
    return Status::Error(strformat(
        "arch: aggregator head_dim = embed_dim/num_heads = %d, the 3D RoPE needs 64", a.head_dim()));
  if (a.img_size % a.patch_size != 0)
    return Status::Error(
        strformat("arch: img_size %d is not a multiple of patch_size %d", a.img_size, a.patch_size));
  if (int64_t{a.pos_grid()} * a.pos_grid() > 4'000'000)
    return Status::Error("arch: pos_embed grid too large");
  if (a.selected_layers.size() != 4) return Status::Error("arch: selected_layers must list 4 block indices");
  for (size_t i = 0; i < 4; ++i) {
    const int l = a.selected_layers[i];
    if (l < 0 || l >= a.depth || (i > 0 && l <= a.selected_layers[i - 1]))
      return Status::Error(
          strformat("arch: selected_layers %s must be strictly increasing indices below depth %d",
                    ints(a.selected_layers.data(), 4).c_str(), a.depth));
  }
  if (a.selected_layers[3] != a.depth - 1)
    return Status::Error(
        strformat("arch: the last selected layer (%d) must be the last block (%d): the camera head "
                  "reads it",
                  a.selected_layers[3], a.depth - 1));

  SURE_RETURN_IF_ERROR(positive("dino.embed_dim", a.dino.embed_dim));
  SURE_RETURN_IF_ERROR(positive("dino.depth", a.dino.depth, kMaxDepth));
  SURE_RETURN_IF_ERROR(positive("dino.num_heads", a.dino.num_heads));
  SURE_RETURN_IF_ERROR(positive("dino.num_registers", a.dino.num_registers, 1024));
  SURE_RETURN_IF_ERROR(positive("dino.mlp_hidden", a.dino.mlp_hidden, 1 << 20));
  SURE_RETURN_IF_ERROR(divisible("dino.embed_dim", a.dino.embed_dim, "dino.num_heads", a.dino.num_heads));
  if (a.dino.embed_dim != a.embed_dim)
    return Status::Error(
        strformat("arch: dino.embed_dim %d must equal embed_dim %d (patch tokens feed the aggregator)",
                  a.dino.embed_dim, a.embed_dim));

  const auto& c = a.camera_head;
  SURE_RETURN_IF_ERROR(positive("camera_head.dim", c.dim));
  SURE_RETURN_IF_ERROR(positive("camera_head.num_heads", c.num_heads));
  SURE_RETURN_IF_ERROR(positive("camera_head.trunk_depth", c.trunk_depth, kMaxDepth));
  SURE_RETURN_IF_ERROR(positive("camera_head.iterations", c.iterations, 64));
  SURE_RETURN_IF_ERROR(positive("camera_head.mlp_hidden", c.mlp_hidden, 1 << 20));
  SURE_RETURN_IF_ERROR(divisible("camera_head.dim", c.dim, "camera_head.num_heads", c.num_heads));
  if (c.dim != 2 * a.embed_dim)
    return Status::Error(
        strformat("arch: camera_head.dim %d must be 2*embed_dim = %d", c.dim, 2 * a.embed_dim));
  if (c.dim % 2 != 0) return Status::Error("arch: camera_head.dim must be even");

  SURE_RETURN_IF_ERROR(positive("dpt.features", a.dpt.features));
  if (a.dpt.features % 2 != 0)
    return Status::Error("arch: dpt.features must be even (output_conv1 halves it)");
  for (int oc : a.dpt.out_channels) SURE_RETURN_IF_ERROR(positive("dpt.out_channels[i]", oc));

  const auto& s = a.sigma_head;
  if (s.present) {
    SURE_RETURN_IF_ERROR(positive("sigma_head.num_heads", s.num_heads));
    SURE_RETURN_IF_ERROR(positive("sigma_head.dim", s.dim));
    SURE_RETURN_IF_ERROR(positive("sigma_head.features", s.features));
    SURE_RETURN_IF_ERROR(positive("sigma_head.decoder_hidden", s.decoder_hidden));
    for (int oc : s.out_channels) SURE_RETURN_IF_ERROR(positive("sigma_head.out_channels[i]", oc));
    SURE_RETURN_IF_ERROR(divisible("sigma_head.dim", s.dim, "sigma_head.num_heads", s.num_heads));
    if (s.dim != 2 * a.embed_dim)
      return Status::Error(
          strformat("arch: sigma_head.dim %d must be 2*embed_dim = %d", s.dim, 2 * a.embed_dim));
  }
  return Status::Ok();
}

Status arch_from_json(std::string_view json, Arch* base) {
  JsonValue root;
  SURE_RETURN_IF_ERROR(json_parse(json, &root));
  if (!root.is_object()) return Status::Error("arch JSON: the top level must be an object");
  Arch a = *base;
  std::set<std::string>& g = a.given;

  ObjectReader top(root, "", &g);
  SURE_RETURN_IF_ERROR(
      top.only({"embed_dim", "num_heads", "depth", "mlp_hidden", "selected_layers", "patch_size", "img_size",
                "dino", "camera_head", "dpt", "point_head", "sigma_head"}));
  SURE_RETURN_IF_ERROR(top.integer("embed_dim", &a.embed_dim));
  SURE_RETURN_IF_ERROR(top.integer("num_heads", &a.num_heads));
  SURE_RETURN_IF_ERROR(top.integer("depth", &a.depth));
  SURE_RETURN_IF_ERROR(top.integer("mlp_hidden", &a.mlp_hidden));
  SURE_RETURN_IF_ERROR(top.int_list("selected_layers", &a.selected_layers, 4));
  SURE_RETURN_IF_ERROR(top.integer("patch_size", &a.patch_size));
  SURE_RETURN_IF_ERROR(top.integer("img_size", &a.img_size));
  SURE_RETURN_IF_ERROR(top.boolean("point_head", &a.point_head));

  const JsonValue* o = nullptr;
  SURE_RETURN_IF_ERROR(sub_object(root, "dino", &o));
  if (o) {
    ObjectReader r(*o, "dino.", &g);
    SURE_RETURN_IF_ERROR(r.only({"embed_dim", "depth", "num_heads", "num_registers", "mlp_hidden"}));
    SURE_RETURN_IF_ERROR(r.integer("embed_dim", &a.dino.embed_dim));
    SURE_RETURN_IF_ERROR(r.integer("depth", &a.dino.depth));
    SURE_RETURN_IF_ERROR(r.integer("num_heads", &a.dino.num_heads));
    SURE_RETURN_IF_ERROR(r.integer("num_registers", &a.dino.num_registers));
    SURE_RETURN_IF_ERROR(r.integer("mlp_hidden", &a.dino.mlp_hidden));
  }
  SURE_RETURN_IF_ERROR(sub_object(root, "camera_head", &o));
  if (o) {
    ObjectReader r(*o, "camera_head.", &g);
    SURE_RETURN_IF_ERROR(r.only({"dim", "num_heads", "trunk_depth", "iterations", "mlp_hidden"}));
    SURE_RETURN_IF_ERROR(r.integer("dim", &a.camera_head.dim));
    SURE_RETURN_IF_ERROR(r.integer("num_heads", &a.camera_head.num_heads));
    SURE_RETURN_IF_ERROR(r.integer("trunk_depth", &a.camera_head.trunk_depth));
    SURE_RETURN_IF_ERROR(r.integer("iterations", &a.camera_head.iterations));
    SURE_RETURN_IF_ERROR(r.integer("mlp_hidden", &a.camera_head.mlp_hidden));
  }
  SURE_RETURN_IF_ERROR(sub_object(root, "dpt", &o));
  if (o) {
    ObjectReader r(*o, "dpt.", &g);
    SURE_RETURN_IF_ERROR(r.only({"features", "out_channels"}));
    SURE_RETURN_IF_ERROR(r.integer("features", &a.dpt.features));
    SURE_RETURN_IF_ERROR(r.int4("out_channels", &a.dpt.out_channels));
  }
  SURE_RETURN_IF_ERROR(sub_object(root, "sigma_head", &o));
  if (o) {
    ObjectReader r(*o, "sigma_head.", &g);
    SURE_RETURN_IF_ERROR(
        r.only({"present", "num_heads", "dim", "features", "out_channels", "decoder_hidden"}));
    SURE_RETURN_IF_ERROR(r.boolean("present", &a.sigma_head.present));
    SURE_RETURN_IF_ERROR(r.integer("num_heads", &a.sigma_head.num_heads));
    SURE_RETURN_IF_ERROR(r.integer("dim", &a.sigma_head.dim));
    SURE_RETURN_IF_ERROR(r.integer("features", &a.sigma_head.features));
    SURE_RETURN_IF_ERROR(r.int4("out_channels", &a.sigma_head.out_channels));
    SURE_RETURN_IF_ERROR(r.integer("decoder_hidden", &a.sigma_head.decoder_hidden));
  }

  // Values derived from a size that the JSON changed follow it unless given themselves.
  const auto given = [&](const char* key) { return g.count(key) > 0; };
  if (given("embed_dim")) {
    if (!given("mlp_hidden")) a.mlp_hidden = 4 * a.embed_dim;
    if (!given("num_heads")) a.num_heads = a.embed_dim / 64;
    if (!given("dino.embed_dim")) a.dino.embed_dim = a.embed_dim;
    if (!given("camera_head.dim")) a.camera_head.dim = 2 * a.embed_dim;
    if (!given("sigma_head.dim")) a.sigma_head.dim = 2 * a.embed_dim;
  }
  if (given("embed_dim") || given("dino.embed_dim")) {
    if (!given("dino.mlp_hidden")) a.dino.mlp_hidden = 4 * a.dino.embed_dim;
    if (!given("dino.num_heads")) a.dino.num_heads = a.dino.embed_dim / 64;
  }
  if (given("embed_dim") || given("camera_head.dim")) {
    if (!given("camera_head.mlp_hidden")) a.camera_head.mlp_hidden = 4 * a.camera_head.dim;
    if (!given("camera_head.num_heads")) a.camera_head.num_heads = a.camera_head.dim / 128;
  }

  *base = std::move(a);
  return Status::Ok();
}

std::string arch_to_json(const Arch& a) {
  const auto& d = a.dino;
  const auto& c = a.camera_head;
  const auto& s = a.sigma_head;
  std::string j = strformat(
      "{\"embed_dim\":%d,\"num_heads\":%d,\"depth\":%d,\"mlp_hidden\":%d,\"selected_layers\":%s,\"patch_"
      "size\":%d,"
      "\"img_size\":%d,",
      a.embed_dim, a.num_heads, a.depth, a.mlp_hidden,
      ints(a.selected_layers.data(), a.selected_layers.size()).c_str(), a.patch_size, a.img_size);
  j += strformat(
      "\"dino\":{\"embed_dim\":%d,\"depth\":%d,\"num_heads\":%d,\"num_registers\":%d,\"mlp_hidden\":%d},",
      d.embed_dim, d.depth, d.num_heads, d.num_registers, d.mlp_hidden);
  j += strformat(
      "\"camera_head\":{\"dim\":%d,\"num_heads\":%d,\"trunk_depth\":%d,\"iterations\":%d,\"mlp_hidden\":%d},",
      c.dim, c.num_heads, c.trunk_depth, c.iterations, c.mlp_hidden);
  j += strformat("\"dpt\":{\"features\":%d,\"out_channels\":%s},", a.dpt.features,
                 ints(a.dpt.out_channels.data(), 4).c_str());
  j += strformat("\"point_head\":%s,", a.point_head ? "true" : "false");
  j += strformat(
      "\"sigma_head\":{\"present\":%s,\"num_heads\":%d,\"dim\":%d,\"features\":%d,\"out_channels\":%s,"
      "\"decoder_hidden\":%d}}",
      s.present ? "true" : "false", s.num_heads, s.dim, s.features, ints(s.out_channels.data(), 4).c_str(),
      s.decoder_hidden);
  return j;
}

int64_t numel(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::string shape_str(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

}  // namespace sure
