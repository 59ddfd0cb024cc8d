// PyTorch zip-pickle checkpoints (torch.save, torch 1.13 and >= 2.1 layouts).
#include <unordered_map>
#include <unordered_set>

#include "weights_tools/checkpoint.h"
#include "weights_tools/pickle_reader.h"
#include "weights_tools/zip_reader.h"

namespace sure::wt {
namespace {

using Kind = PyObject::Kind;

// Highest element index a strided view touches, checked to fit in the storage.
Status check_extent(const std::string& name, const PyObject& t, int64_t storage_numel) {
  // The element count first, bounded at every step (sizes of 2^32 in several dimensions must not wrap).
  int64_t count = 1;
  for (int64_t s : t.sizes) {
    if (s < 0 || (s > 0 && count > (int64_t{1} << 40) / s))
      return Status::Error(strformat("tensor %s: too many elements", name.c_str()));
    count *= s;
  }
  if (count == 0) return Status::Ok();  // empty: touches nothing
  // Each |(size - 1) * stride| < 2^40 * 2^63, non-zero for at most 40 dimensions (sizes >= 2, count <= 2^40):
  // no __int128 overflow.
  __int128 first = t.offset, last = t.offset;
  for (size_t d = 0; d < t.sizes.size(); ++d) {
    const __int128 reach = static_cast<__int128>(t.sizes[d] - 1) * t.strides[d];
    (reach < 0 ? first : last) += reach;
  }
  if (first < 0)
    return Status::Error(strformat("tensor %s: its offset/strides reach before the storage", name.c_str()));
  if (last >= storage_numel)
    return Status::Error(
        strformat("tensor %s: its size/stride/offset reach element %lld of a %lld-element storage",
                  name.c_str(), static_cast<long long>(last), static_cast<long long>(storage_numel)));
  return Status::Ok();
}

const PyObject* dict_get(const Pickle& p, const PyObject& dict, const char* key) {
  for (size_t k = 0; k + 1 < dict.items.size(); k += 2) {
    const PyObject& kk = p.at(dict.items[k]);
    if (kk.kind == Kind::string && kk.s == key) return &p.at(dict.items[k + 1]);
  }
  return nullptr;
}

}  // namespace

Status read_torch_zip(const uint8_t* data, uint64_t size, std::vector<SourceTensor>* out) {
  ZipArchive zip;
  SURE_RETURN_IF_ERROR(ZipArchive::open(data, size, &zip));
  const ZipEntry* pkl = nullptr;
  for (const auto& e : zip.entries()) {
    const size_t slash = e.name.find('/');
    if (slash != std::string::npos && e.name.compare(slash, std::string::npos, "/data.pkl") == 0) {
      if (pkl) return Status::Error("PyTorch checkpoint: more than one data.pkl in the archive");
      pkl = &e;
    }
  }
  if (!pkl) return Status::Error("PyTorch checkpoint: no <name>/data.pkl in the zip archive");
  const std::string prefix = pkl->name.substr(0, pkl->name.size() - 8);  // "<name>/"

  if (const ZipEntry* bo = zip.find(prefix + "byteorder")) {
    const uint8_t* p;
    uint64_t n;
    SURE_RETURN_IF_ERROR(zip.read(*bo, &p, &n));
    if (std::string(reinterpret_cast<const char*>(p), n) != "little")
      return Status::Error(
          "PyTorch checkpoint: byteorder is not \"little\" (big-endian checkpoints are not supported)");
  }

  const uint8_t* pk;
  uint64_t pk_size;
  SURE_RETURN_IF_ERROR(zip.read(*pkl, &pk, &pk_size));
  Pickle pickle;
  SURE_RETURN_IF_ERROR(parse_pickle(pk, pk_size, &pickle));

  const PyObject* dict = &pickle.at(pickle.root);
  if (dict->kind == Kind::opaque)
    return Status::Error(
        strformat("PyTorch checkpoint: the pickled object is %s, never called, not a dict", dict->s.c_str()));
  if (dict->kind != Kind::dict) return Status::Error("PyTorch checkpoint: the pickled object is not a dict");
  for (const char* key : {"model", "state_dict", "sigma_head"}) {
    const PyObject* sub = dict_get(pickle, *dict, key);
    if (sub && sub->kind == Kind::dict) {
      dict = sub;
      break;
    }
  }

  struct Blob {
    const uint8_t* p;
    uint64_t n;
  };
  std::unordered_map<std::string, Blob> storages;
  std::unordered_set<std::string> names;
  std::vector<SourceTensor> tensors;
  for (size_t k = 0; k + 1 < dict->items.size(); k += 2) {
    const PyObject& key = pickle.at(dict->items[k]);
    const PyObject& val = pickle.at(dict->items[k + 1]);
    if (key.kind != Kind::string)
      return Status::Error("PyTorch checkpoint: a state-dict key is not a string");
    const char* name = key.s.c_str();
    if (val.kind == Kind::opaque)
      return Status::Error(strformat("PyTorch checkpoint: entry %s is a %s, not a float32/bf16/f16 tensor",
                                     name, val.s.c_str()));
    if (val.kind != Kind::tensor)
      return Status::Error(strformat("PyTorch checkpoint: entry %s is not a tensor", name));
    if (!names.insert(key.s).second)
      return Status::Error(strformat("PyTorch checkpoint: duplicate key %s", name));
    const PyObject& st = pickle.at(val.storage);
    auto it = storages.find(st.s);
    if (it == storages.end()) {
      const ZipEntry* e = zip.find(prefix + "data/" + st.s);
      if (!e)
        return Status::Error(
            strformat("tensor %s: storage %s is missing from the archive", name, st.s.c_str()));
      Blob b;
      SURE_RETURN_IF_ERROR(zip.read(*e, &b.p, &b.n));
      it = storages.emplace(st.s, b).first;
    }
    const uint64_t elsize = dtype_size(st.dtype);
    if (static_cast<uint64_t>(st.i) > it->second.n / elsize ||
        it->second.n != static_cast<uint64_t>(st.i) * elsize)
      return Status::Error(strformat("tensor %s: storage %s holds %llu bytes, expected %lld %s elements",
                                     name, st.s.c_str(), static_cast<unsigned long long>(it->second.n),
                                     static_cast<long long>(st.i), dtype_name(st.dtype)));
    SURE_RETURN_IF_ERROR(check_extent(key.s, val, st.i));
    SourceTensor t;
    t.name = key.s;
    t.dtype = st.dtype;
    t.shape = val.sizes;
    t.strides = val.strides;
    t.offset = val.offset;
    t.data = it->second.p;
    t.storage_numel = st.i;
    tensors.push_back(std::move(t));
  }
  *out = std::move(tensors);
  return Status::Ok();
}

}  // namespace sure::wt
