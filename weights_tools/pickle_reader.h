// A pickle parser for untrusted PyTorch state dicts. It builds plain data, never executes anything, and knows
// only the opcodes and globals a checkpoint needs:
//   opcodes  PROTO FRAME STOP MARK POP POP_MARK NONE NEWTRUE NEWFALSE BININT BININT1 BININT2 LONG1 BINFLOAT
//            BINUNICODE SHORT_BINUNICODE BINUNICODE8 BINBYTES SHORT_BINBYTES EMPTY_DICT DICT EMPTY_LIST LIST
//            EMPTY_TUPLE TUPLE TUPLE1 TUPLE2 TUPLE3 SETITEM SETITEMS APPEND APPENDS BUILD BINGET LONG_BINGET
//            BINPUT LONG_BINPUT MEMOIZE GLOBAL STACK_GLOBAL REDUCE BINPERSID
//            NEWOBJ NEWOBJ_EX
//   globals  collections.OrderedDict, torch._utils._rebuild_tensor_v2, torch.<Type>Storage
// REDUCE builds OrderedDict() and _rebuild_tensor_v2(storage, offset, size, stride, requires_grad,
// hooks[, metadata]); BINPERSID only ('storage', StorageClass, key, location, numel). A training checkpoint
// holds more than the weights (optimizer state, an argparse.Namespace, NumPy scalars, int64 or uint8
// tensors): any other global is an *opaque* object that is never called, and REDUCE / NEWOBJ / BUILD on it
// give opaque objects too, as does a tensor of a storage type other than Float/BFloat16/Half. They may sit
// anywhere except in the state dict itself (read_torch_zip names such an entry). Anything else is an error
// naming the opcode. Objects live in one arena indexed by position, so cycles and deep nesting cannot exhaust
// the stack, and memory is capped in bytes (kMaxPickleMemory), whatever the input's objects are.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/format/dtype.h"
#include "runtime/format/status.h"

namespace sure::wt {

enum class PyGlobal : uint8_t { ordered_dict, rebuild_tensor_v2, storage_class, other_storage, other };

struct PyObject {
  enum class Kind : uint8_t {
    none,
    boolean,
    integer,
    floating,
    string,
    bytes,
    tuple,
    list,
    dict,
    global,
    storage,
    tensor,
    opaque  // a never-called object of a global we do not know (`s`: what it is, for messages)
  };
  Kind kind = Kind::none;
  int64_t i = 0;                // integer, boolean
  double f = 0;                 // floating
  std::string s;                // string, bytes; storage: its key; global, opaque: the Python name
  std::vector<uint32_t> items;  // tuple/list elements; dict: key, value, key, value ...
  PyGlobal global = PyGlobal::ordered_dict;
  DType dtype = DType::f32;  // storage_class global, storage
  // storage: numel in `i`. tensor: storage object index, element offset, sizes, strides.
  uint32_t storage = 0;
  int64_t offset = 0;
  std::vector<int64_t> sizes, strides;
};

struct Pickle {
  std::vector<PyObject> objects;
  uint32_t root = 0;
  const PyObject& at(uint32_t i) const { return objects[i]; }
};

constexpr uint64_t kMaxPickleBytes = 16ull << 20;  // a full state dict pickle is ~0.3 MB
constexpr uint32_t kMaxPickleObjects = 1u << 21;
constexpr uint64_t kMaxPickleMemory = 64ull << 20;  // bytes the parse may hold: objects, stack, memo

Status parse_pickle(const uint8_t* data, uint64_t size, Pickle* out);

}  // namespace sure::wt
