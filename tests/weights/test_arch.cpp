// Architecture: JSON form, expected tensors against the official state-dict listing and the golden
// checkpoints, shape inference and its errors.
#include <doctest/doctest.h>

#include <fstream>
#include <sstream>

#include "runtime/format/arch.h"
#include "runtime/format/json.h"
#include "runtime/format/tensor_table.h"
#include "tests/weights/weights_test_util.h"
#include "weights_tools/checkpoint.h"

using namespace sure;

namespace {

// lingbot-map-state-dict.tsv: "name<TAB>[d0, d1, ...]" lines after '#' comments.
std::vector<TensorSpec> read_tsv(const std::string& path) {
  std::ifstream f(path);
  std::vector<TensorSpec> out;
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t tab = line.find('\t');
    TensorSpec t;
    t.name = line.substr(0, tab);
    std::string dims = line.substr(tab + 1);
    for (char& c : dims)
      if (c == '[' || c == ']' || c == ',') c = ' ';
    std::istringstream ss(dims);
    int64_t d;
    while (ss >> d) t.shape.push_back(d);
    out.push_back(t);
  }
  return out;
}

TensorShapeLookup lookup_of(const std::vector<wt::SourceTensor>& ts) {
  return [&ts](std::string_view n) -> const std::vector<int64_t>* {
    for (const auto& t : ts)
      if (t.name == n) return &t.shape;
    return nullptr;
  };
}

int64_t total(const std::vector<TensorSpec>& v) {
  int64_t n = 0;
  for (const auto& t : v) n += numel(t.shape);
  return n;
}

}  // namespace

TEST_CASE("default arch lists exactly the official state dict (lingbot-map-state-dict.tsv)") {
  const auto tsv_path = (test::shared_dir() / "docs/lingbot-map-state-dict.tsv").string();
  if (!test::have_shared("docs/lingbot-map-state-dict.tsv")) return;
  const auto tsv = read_tsv(tsv_path);
  REQUIRE(tsv.size() == 1404);  // the enable_point=True superset listed in the file

  std::vector<TensorSpec> no_point;
  for (const auto& t : tsv)
    if (t.name.rfind("point_head.", 0) != 0) no_point.push_back(t);
  const Arch a;
  const auto e = expected_tensors(a);
  REQUIRE(e.size() == no_point.size());
  for (size_t i = 0; i < e.size(); ++i) {
    CAPTURE(i);
    CHECK(e[i].name == no_point[i].name);
    CHECK(e[i].shape == no_point[i].shape);
  }
  // Numbers from the spec's §6 table (independent of the TSV).
  CHECK(e.size() == 1342);
  CHECK(total(e) == 1'157'943'540);

  Arch p;
  p.point_head = true;
  const auto ep = expected_tensors(p);
  REQUIRE(ep.size() == tsv.size());
  for (size_t i = 0; i < ep.size(); ++i) {
    CAPTURE(tsv[i].name);
    CHECK(ep[i].name == tsv[i].name);
    CHECK(ep[i].shape == tsv[i].shape);
  }
  CHECK(total(ep) == 1'190'598'168);
}

TEST_CASE("full-size sigma head: 71 tensors, 49,782,114 parameters (sigma-head.md)") {
  Arch a;
  a.sigma_head.present = true;
  const auto e = expected_tensors(a);
  std::vector<TensorSpec> s;
  for (const auto& t : e)
    if (t.name.rfind("sigma_head.", 0) == 0) s.push_back(t);
  CHECK(s.size() == 71);
  CHECK(total(s) == 49'782'114);
}

TEST_CASE(
    "tensor table: the Linear and convolution weights are exactly the rank >= 2 weights; lookup by name") {
  Arch a;
  a.point_head = true;
  a.sigma_head.present = true;
  const TensorTable table(a);
  int weights = 0;
  for (const auto& t : table.specs()) {
    CAPTURE(t.name);
    const bool weight = t.name.size() >= 6 && t.name.compare(t.name.size() - 6, 6, "weight") == 0;
    CHECK((t.role != TensorRole::param) == (weight && t.shape.size() >= 2));
    if (t.role == TensorRole::linear) CHECK(t.shape.size() == 2);
    if (t.role == TensorRole::conv) CHECK(t.shape.size() == 4);
    weights += t.role != TensorRole::param;
    REQUIRE(table.find(t.name) == &t);
  }
  CHECK(weights > 0);
  CHECK(table.find("aggregator.frame_blocks.0.attn.qkv.weight")->role == TensorRole::linear);
  CHECK(table.find("depth_head.resize_layers.0.weight")->role == TensorRole::conv);
  CHECK(table.find("aggregator.frame_blocks.24.attn.qkv.weight") == nullptr);
}

TEST_CASE("tiny golden: inferred arch reproduces the checkpoint's names, order and shapes") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  wt::Checkpoint pt, st;
  REQUIRE(wt::read_checkpoint(test::golden("weights.pt"), &pt).ok());
  REQUIRE(wt::read_checkpoint(test::golden("weights.safetensors"), &st).ok());
  CHECK(pt.tensors.size() == 386);
  CHECK(st.tensors.size() == 386);

  Arch a;
  REQUIRE(arch_from_json(test::read_bytes(test::tiny_arch_json()), &a).ok());
  const Status s = infer_arch(lookup_of(pt.tensors), &a);
  REQUIRE_MESSAGE(s.ok(), s.message());
  // README §3 of the golden case.
  CHECK(a.embed_dim == 128);
  CHECK(a.num_heads == 2);
  CHECK(a.depth == 6);
  CHECK(a.mlp_hidden == 512);
  CHECK(a.dino.embed_dim == 128);
  CHECK(a.dino.depth == 2);
  CHECK(a.dino.num_heads == 2);
  CHECK(a.dino.num_registers == 4);
  CHECK(a.camera_head.dim == 256);
  CHECK(a.camera_head.num_heads == 2);
  CHECK(a.camera_head.trunk_depth == 4);
  CHECK(a.dpt.features == 32);
  CHECK(a.dpt.out_channels == std::array<int, 4>{32, 64, 96, 96});
  CHECK(a.img_size == 518);
  CHECK(a.patch_size == 14);
  CHECK(!a.sigma_head.present);
  CHECK(!a.point_head);

  // The .pt pickle is the official state_dict() order.
  const auto e = expected_tensors(a);
  REQUIRE(e.size() == pt.tensors.size());
  for (size_t i = 0; i < e.size(); ++i) {
    CAPTURE(e[i].name);
    CHECK(e[i].name == pt.tensors[i].name);
    CHECK(e[i].shape == pt.tensors[i].shape);
  }
  std::vector<TensorSpec> have;
  for (const auto& t : st.tensors) have.push_back({t.name, t.shape});
  CHECK(check_tensor_set(a, have).ok());
  CHECK(total(e) == 6'848'292);  // README §2
}

TEST_CASE("sigma head golden: sizes inferred, names in state-dict order") {
  if (!test::have_shared("golden/lingbot-tiny-a/sigma_head/weights.pt")) return;
  wt::Checkpoint main, sig;
  REQUIRE(wt::read_checkpoint(test::golden("weights.pt"), &main).ok());
  REQUIRE(wt::read_checkpoint(test::golden("sigma_head/weights.pt"), &sig).ok());
  REQUIRE(sig.tensors.size() == 71);
  std::vector<wt::SourceTensor> all = main.tensors;
  for (auto t : sig.tensors) {
    t.name = "sigma_head." + t.name;
    all.push_back(t);
  }
  Arch a;
  REQUIRE(arch_from_json(test::read_bytes(test::tiny_arch_json()), &a).ok());
  const Status s = infer_arch(lookup_of(all), &a);
  REQUIRE_MESSAGE(s.ok(), s.message());
  CHECK(a.sigma_head.present);
  CHECK(a.sigma_head.dim == 256);
  CHECK(a.sigma_head.features == 32);
  CHECK(a.sigma_head.out_channels == std::array<int, 4>{32, 64, 96, 96});
  CHECK(a.sigma_head.decoder_hidden == 32);
  CHECK(a.sigma_head.num_heads == 8);
  const auto e = expected_tensors(a);
  REQUIRE(e.size() == all.size());
  for (size_t i = 0; i < e.size(); ++i) {
    CAPTURE(e[i].name);
    CHECK(e[i].name == all[i].name);
    CHECK(e[i].shape == all[i].shape);
  }
}

TEST_CASE("arch JSON: round trip, derived sizes, strictness") {
  Arch a;
  a.selected_layers = {1, 2, 3, 5};
  a.depth = 6;
  a.sigma_head.present = true;
  a.sigma_head.num_heads = 4;
  Arch b;
  REQUIRE(arch_from_json(arch_to_json(a), &b).ok());
  CHECK(arch_to_json(b) == arch_to_json(a));
  CHECK(validate_arch(b).ok());

  // The issue's example form, verbatim.
  Arch c;
  const char* form =
      R"({"embed_dim":1024,"num_heads":16,"depth":24,"selected_layers":[4,11,17,23],"patch_size":14,"img_size":518,
  "dino":{"embed_dim":1024,"depth":24,"num_heads":16,"num_registers":4},
  "camera_head":{"dim":2048,"num_heads":16,"trunk_depth":4,"iterations":4},
  "dpt":{"features":256,"out_channels":[256,512,1024,1024]},"sigma_head":{"num_heads":8}})";
  REQUIRE(arch_from_json(form, &c).ok());
  CHECK(arch_to_json(c) == arch_to_json(Arch{}));

  Arch d;
  REQUIRE(arch_from_json(R"({"embed_dim":128,"depth":6,"selected_layers":[1,3,4,5]})", &d).ok());
  CHECK(d.mlp_hidden == 512);
  CHECK(d.num_heads == 2);
  CHECK(d.dino.embed_dim == 128);
  CHECK(d.dino.num_heads == 2);
  CHECK(d.camera_head.dim == 256);
  CHECK(d.camera_head.num_heads == 2);
  CHECK(d.camera_head.mlp_hidden == 1024);
  CHECK(validate_arch(d).ok());

  Arch e;
  const Status unknown = arch_from_json(R"({"embed_dimm":3})", &e);
  CHECK(!unknown.ok());
  CHECK(unknown.message().find("embed_dimm") != std::string::npos);
  CHECK(!arch_from_json(R"({"depth":-1})", &e).ok());
  CHECK(!arch_from_json(R"({"depth":2.5})", &e).ok());
  CHECK(!arch_from_json(R"({"selected_layers":[1,2,3]})", &e).ok());
  CHECK(!arch_from_json(R"({"dino":[]})", &e).ok());
  CHECK(!arch_from_json(R"([1])", &e).ok());
  Arch f;
  REQUIRE(arch_from_json(R"({"selected_layers":[3,2,1,23]})", &f).ok());
  CHECK(!validate_arch(f).ok());
  Arch g;
  REQUIRE(arch_from_json(R"({"num_heads":8})", &g).ok());
  const Status hd = validate_arch(g);  // head_dim 128: the 3D RoPE needs 64
  CHECK(!hd.ok());
  CHECK(hd.message().find("head_dim") != std::string::npos);
}

TEST_CASE("infer_arch: a JSON value contradicting a shape is an error naming the tensor") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  wt::Checkpoint st;
  REQUIRE(wt::read_checkpoint(test::golden("weights.safetensors"), &st).ok());
  {
    Arch a;
    REQUIRE(arch_from_json(R"({"selected_layers":[1,3,4,5],"embed_dim":256})", &a).ok());
    const Status s = infer_arch(lookup_of(st.tensors), &a);
    REQUIRE(!s.ok());
    CHECK(s.message().find("aggregator.camera_token") != std::string::npos);
  }
  {
    Arch a;
    REQUIRE(arch_from_json(R"({"selected_layers":[1,3,4,5],"dino":{"depth":3}})", &a).ok());
    const Status s = infer_arch(lookup_of(st.tensors), &a);
    REQUIRE(!s.ok());
    CHECK(s.message().find("aggregator.patch_embed.blocks.*.norm1.weight") != std::string::npos);
  }
  {
    Arch a;  // no selected_layers for a depth-6 model
    const Status s = infer_arch(lookup_of(st.tensors), &a);
    REQUIRE(!s.ok());
    CHECK(s.message().find("selected_layers") != std::string::npos);
  }
  {
    std::vector<wt::SourceTensor> missing;
    for (const auto& t : st.tensors)
      if (t.name != "camera_head.token_norm.weight") missing.push_back(t);
    Arch a;
    REQUIRE(arch_from_json(test::read_bytes(test::tiny_arch_json()), &a).ok());
    const Status s = infer_arch(lookup_of(missing), &a);
    REQUIRE(!s.ok());
    CHECK(s.message().find("camera_head.token_norm.weight") != std::string::npos);
  }
}
