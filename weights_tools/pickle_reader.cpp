#include "weights_tools/pickle_reader.h"

#include <algorithm>
#include <cstring>
#include <unordered_map>

namespace sure::wt {
namespace {

using Kind = PyObject::Kind;

class Parser {
 public:
  Parser(const uint8_t* d, uint64_t n, Pickle* out) : d_(d), n_(n), out_(out) {
    charge(out->objects.capacity() * sizeof(PyObject));
  }

  Status run() {
    for (;;) {
      if (p_ >= n_) return fail("pickle ends without STOP");
      const uint64_t at = p_;
      const uint8_t op = d_[p_++];
      Status st = step(op);
      if (st.ok() && too_many_)
        st = fail(strformat("more than %u objects: not a state dict", kMaxPickleObjects));
      if (st.ok() && bytes_ > kMaxPickleMemory)
        st = fail(strformat("more than %llu MiB of objects: not a state dict",
                            static_cast<unsigned long long>(kMaxPickleMemory >> 20)));
      if (!st.ok())
        return Status::Error(strformat("pickle: %s (opcode 0x%02x at byte %llu)", st.message().c_str(), op,
                                       static_cast<unsigned long long>(at)));
      if (stopped_) return Status::Ok();
    }
  }

 private:
  static Status fail(const std::string& m) { return Status::Error(m); }

  bool take(uint64_t k, const uint8_t** p) {
    if (k > n_ - p_) return false;
    *p = d_ + p_;
    p_ += k;
    return true;
  }
  template <class T>
  bool le(T* v) {
    const uint8_t* p;
    if (!take(sizeof(T), &p)) return false;
    std::memcpy(v, p, sizeof(T));
    return true;
  }

  // Counts the bytes the parse holds (arena, payloads, stack, marks, memo), so a flood of small objects is
  // refused by what it costs, whatever the objects are.
  void charge(uint64_t bytes) { bytes_ += bytes; }
  template <class T>
  void append(std::vector<T>* v, const T* b, const T* e) {
    const size_t cap = v->capacity();
    v->insert(v->end(), b, e);
    charge((v->capacity() - cap) * sizeof(T));
  }
  uint32_t make(PyObject o) {
    if (out_->objects.size() >= kMaxPickleObjects) too_many_ = true;
    charge(o.s.size() + o.items.size() * sizeof(uint32_t) +
           (o.sizes.size() + o.strides.size()) * sizeof(int64_t));
    append(&out_->objects, &o, &o + 1);
    return static_cast<uint32_t>(out_->objects.size() - 1);
  }
  PyObject& obj(uint32_t i) { return out_->objects[i]; }
  void push(uint32_t i) { append(&stack_, &i, &i + 1); }
  void push_new(PyObject o) { push(make(std::move(o))); }
  Status pop(uint32_t* i) {
    if (stack_.size() <= floor()) return fail("stack underflow");
    *i = stack_.back();
    stack_.pop_back();
    return Status::Ok();
  }
  size_t floor() const { return marks_.empty() ? 0 : marks_.back(); }
  // Pops everything above the last MARK (and the mark itself).
  Status pop_mark(std::vector<uint32_t>* items) {
    if (marks_.empty()) return fail("no MARK on the stack");
    const size_t m = marks_.back();
    marks_.pop_back();
    items->assign(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return Status::Ok();
  }
  Status top(uint32_t* i) {
    if (stack_.size() <= floor()) return fail("stack underflow");
    *i = stack_.back();
    return Status::Ok();
  }

  Status string_op(uint64_t len, Kind kind) {
    if (len > n_ - p_) return fail("string runs past the end of the pickle");
    PyObject o;
    o.kind = kind;
    o.s.assign(reinterpret_cast<const char*>(d_ + p_), len);
    p_ += len;
    push_new(std::move(o));
    return Status::Ok();
  }

  void int_op(int64_t v) {
    PyObject o;
    o.kind = Kind::integer;
    o.i = v;
    push_new(std::move(o));
  }

  Status line(std::string* s) {
    constexpr size_t kMaxLine = 256;
    s->clear();
    while (p_ < n_ && d_[p_] != '\n') {
      if (s->size() >= kMaxLine) return fail("GLOBAL name too long");
      s->push_back(static_cast<char>(d_[p_++]));
    }
    if (p_ >= n_) return fail("GLOBAL line runs past the end of the pickle");
    ++p_;
    return Status::Ok();
  }

  void global(const std::string& module, const std::string& name) {
    PyObject o;
    o.kind = Kind::global;
    o.s = module + "." + name;
    const bool storage =
        module == "torch" && name.size() > 7 && name.compare(name.size() - 7, 7, "Storage") == 0;
    if (module == "collections" && name == "OrderedDict") {
      o.global = PyGlobal::ordered_dict;
    } else if (module == "torch._utils" && name == "_rebuild_tensor_v2") {
      o.global = PyGlobal::rebuild_tensor_v2;
    } else if (module == "torch" &&
               (name == "FloatStorage" || name == "BFloat16Storage" || name == "HalfStorage")) {
      o.global = PyGlobal::storage_class;
      o.dtype = name == "FloatStorage" ? DType::f32 : name == "BFloat16Storage" ? DType::bf16 : DType::f16;
    } else {
      o.global = storage ? PyGlobal::other_storage : PyGlobal::other;
    }
    push_new(std::move(o));
  }

  // An object that is never built: what REDUCE and NEWOBJ give for a global we do not know ("name(...)"), and
  // BINPERSID for a storage of another element type (global other_storage, "torch.LongStorage").
  void opaque(const std::string& what, PyGlobal g = PyGlobal::other) {
    PyObject o;
    o.kind = Kind::opaque;
    o.s = what;
    o.global = g;
    push_new(std::move(o));
  }

  // NEWOBJ (cls, args) and NEWOBJ_EX (cls, args, kwargs): only of opaque globals.
  Status newobj(bool ex) {
    uint32_t kwargs, args, cls;
    if (ex) SURE_RETURN_IF_ERROR(pop(&kwargs));
    SURE_RETURN_IF_ERROR(pop(&args));
    SURE_RETURN_IF_ERROR(pop(&cls));
    if (!is(cls, Kind::global) || obj(cls).global != PyGlobal::other)
      return fail("NEWOBJ of something other than an unknown class");
    opaque(obj(cls).s + "(...)");
    return Status::Ok();
  }

  bool is(uint32_t i, Kind k) const { return out_->objects[i].kind == k; }

  Status int_tuple(uint32_t t, const char* what, std::vector<int64_t>* v) {
    if (!is(t, Kind::tuple)) return fail(std::string("_rebuild_tensor_v2: ") + what + " is not a tuple");
    constexpr size_t kMaxRank = 8;
    if (obj(t).items.size() > kMaxRank)
      return fail(std::string("_rebuild_tensor_v2: ") + what + " has too many dimensions");
    v->clear();
    for (uint32_t e : obj(t).items) {
      if (!is(e, Kind::integer) || obj(e).i < 0 || obj(e).i > (int64_t{1} << 40))
        return fail(std::string("_rebuild_tensor_v2: ") + what +
                    " holds a non-integer or out-of-range value");
      v->push_back(obj(e).i);
    }
    return Status::Ok();
  }

  Status reduce() {
    uint32_t args, fn;
    SURE_RETURN_IF_ERROR(pop(&args));
    SURE_RETURN_IF_ERROR(pop(&fn));
    if (!is(fn, Kind::global)) return fail("REDUCE on a non-callable");
    if (!is(args, Kind::tuple)) return fail("REDUCE arguments are not a tuple");
    const auto a = obj(args).items;  // copy: make() below may reallocate the arena
    const PyGlobal g = obj(fn).global;
    if (g == PyGlobal::other) {
      opaque(obj(fn).s + "(...)");
      return Status::Ok();
    }
    if (g == PyGlobal::ordered_dict) {
      if (!a.empty()) return fail("OrderedDict() with arguments is not supported");
      PyObject o;
      o.kind = Kind::dict;
      push_new(std::move(o));
      return Status::Ok();
    }
    if (g != PyGlobal::rebuild_tensor_v2) return fail("REDUCE on a storage class is not allowed");
    if (a.size() != 6 && a.size() != 7) return fail("_rebuild_tensor_v2 takes 6 or 7 arguments");
    for (size_t k = 0; k < a.size(); ++k)
      if (is(a[k], Kind::opaque) && !(k == 0 && obj(a[0]).global == PyGlobal::other_storage))
        return fail(
            strformat("_rebuild_tensor_v2: argument %zu is %s, never called", k, obj(a[k]).s.c_str()));
    if (is(a[0], Kind::opaque)) {  // a tensor of another element type (int64, uint8, ...)
      opaque("tensor of " + obj(a[0]).s);
      return Status::Ok();
    }
    if (!is(a[0], Kind::storage)) return fail("_rebuild_tensor_v2: argument 0 is not a storage");
    if (!is(a[1], Kind::integer) || obj(a[1]).i < 0) return fail("_rebuild_tensor_v2: bad storage offset");
    PyObject t;
    t.kind = Kind::tensor;
    t.storage = a[0];
    t.dtype = obj(a[0]).dtype;
    t.offset = obj(a[1]).i;
    SURE_RETURN_IF_ERROR(int_tuple(a[2], "size", &t.sizes));
    SURE_RETURN_IF_ERROR(int_tuple(a[3], "stride", &t.strides));
    if (t.sizes.size() != t.strides.size()) return fail("_rebuild_tensor_v2: size and stride ranks differ");
    if (!is(a[4], Kind::boolean)) return fail("_rebuild_tensor_v2: requires_grad is not a bool");
    if (!is(a[5], Kind::dict)) return fail("_rebuild_tensor_v2: backward hooks are not a dict");
    if (a.size() == 7 && !is(a[6], Kind::dict) && !is(a[6], Kind::none))
      return fail("_rebuild_tensor_v2: bad metadata");
    push_new(std::move(t));
    return Status::Ok();
  }

  Status persid() {
    uint32_t pid;
    SURE_RETURN_IF_ERROR(pop(&pid));
    if (!is(pid, Kind::tuple)) return fail("BINPERSID id is not a tuple");
    const auto a = obj(pid).items;
    if (a.size() != 5 || !is(a[0], Kind::string) || obj(a[0]).s != "storage")
      return fail("BINPERSID id is not ('storage', class, key, location, numel)");
    const bool other = is(a[1], Kind::global) && obj(a[1]).global == PyGlobal::other_storage;
    if (!other && (!is(a[1], Kind::global) || obj(a[1]).global != PyGlobal::storage_class))
      return fail("BINPERSID storage class is not a torch storage");
    if (!is(a[2], Kind::string) || !is(a[3], Kind::string))
      return fail("BINPERSID key/location are not strings");
    if (!is(a[4], Kind::integer) || obj(a[4]).i < 0)
      return fail("BINPERSID numel is not a non-negative integer");
    if (other) {  // its bytes are never read
      opaque(obj(a[1]).s, PyGlobal::other_storage);
      return Status::Ok();
    }
    PyObject s;
    s.kind = Kind::storage;
    s.dtype = obj(a[1]).dtype;
    s.s = obj(a[2]).s;
    s.i = obj(a[4]).i;
    push_new(std::move(s));
    return Status::Ok();
  }

  Status setitems(uint32_t dict, const std::vector<uint32_t>& kv) {
    if (!is(dict, Kind::dict)) return fail("SETITEM(S) target is not a dict");
    if (kv.size() % 2) return fail("SETITEMS with an odd number of items");
    append(&obj(dict).items, kv.data(), kv.data() + kv.size());
    return Status::Ok();
  }

  Status appends(uint32_t list, const std::vector<uint32_t>& v) {
    if (!is(list, Kind::list)) return fail("APPEND(S) target is not a list");
    append(&obj(list).items, v.data(), v.data() + v.size());
    return Status::Ok();
  }

  Status memo_put(uint64_t key) {
    uint32_t t;
    SURE_RETURN_IF_ERROR(top(&t));
    if (memo_.insert_or_assign(key, t).second) charge(kMemoEntryBytes);
    return Status::Ok();
  }
  Status memo_get(uint64_t key) {
    const auto it = memo_.find(key);
    if (it == memo_.end())
      return fail(strformat("memo key %llu was never stored", static_cast<unsigned long long>(key)));
    push(it->second);
    return Status::Ok();
  }

  Status step(uint8_t op) {
    const uint8_t* b;
    switch (op) {
      case 0x80: {  // PROTO
        if (!take(1, &b)) return fail("truncated PROTO");
        if (*b < 2 || *b > 5) return fail(strformat("unsupported pickle protocol %u", *b));
        return Status::Ok();
      }
      case 0x95: {  // FRAME (length is advisory)
        uint64_t len;
        return le(&len) ? Status::Ok() : fail("truncated FRAME");
      }
      case '.': {  // STOP
        uint32_t r;
        SURE_RETURN_IF_ERROR(pop(&r));
        if (!stack_.empty() || !marks_.empty()) return fail("STOP with extra items on the stack");
        out_->root = r;
        stopped_ = true;
        return Status::Ok();
      }
      case '(': {
        const size_t m = stack_.size();
        append(&marks_, &m, &m + 1);
      }
        return Status::Ok();  // MARK
      case '0': {             // POP
        uint32_t x;
        return pop(&x);
      }
      case '1': {  // POP_MARK
        std::vector<uint32_t> v;
        return pop_mark(&v);
      }
      case 'N':
        push_new(PyObject{});
        return Status::Ok();
      case 0x88:
      case 0x89: {  // NEWTRUE / NEWFALSE
        PyObject o;
        o.kind = Kind::boolean;
        o.i = op == 0x88;
        push_new(std::move(o));
        return Status::Ok();
      }
      case 'J': {  // BININT
        int32_t v;
        if (!le(&v)) return fail("truncated BININT");
        int_op(v);
        return Status::Ok();
      }
      case 'K': {  // BININT1
        uint8_t v;
        if (!le(&v)) return fail("truncated BININT1");
        int_op(v);
        return Status::Ok();
      }
      case 'M': {  // BININT2
        uint16_t v;
        if (!le(&v)) return fail("truncated BININT2");
        int_op(v);
        return Status::Ok();
      }
      case 0x8a: {  // LONG1
        uint8_t n;
        if (!le(&n) || !take(n, &b)) return fail("truncated LONG1");
        if (n > 8) return fail("LONG1 integer wider than 64 bits");
        uint64_t u = 0;
        for (int k = 0; k < n; ++k) u |= uint64_t{b[k]} << (8 * k);
        if (n > 0 && n < 8 && (b[n - 1] & 0x80)) u |= ~uint64_t{0} << (8 * n);  // sign-extend
        int_op(static_cast<int64_t>(u));
        return Status::Ok();
      }
      case 'G': {  // BINFLOAT, big-endian
        if (!take(8, &b)) return fail("truncated BINFLOAT");
        uint64_t u = 0;
        for (int k = 0; k < 8; ++k) u = (u << 8) | b[k];
        PyObject o;
        o.kind = Kind::floating;
        std::memcpy(&o.f, &u, 8);
        push_new(std::move(o));
        return Status::Ok();
      }
      case 'X': {  // BINUNICODE
        uint32_t len;
        if (!le(&len)) return fail("truncated BINUNICODE");
        return string_op(len, Kind::string);
      }
      case 0x8c: {  // SHORT_BINUNICODE
        uint8_t len;
        if (!le(&len)) return fail("truncated SHORT_BINUNICODE");
        return string_op(len, Kind::string);
      }
      case 0x8d: {  // BINUNICODE8
        uint64_t len;
        if (!le(&len)) return fail("truncated BINUNICODE8");
        return string_op(len, Kind::string);
      }
      case 'B': {  // BINBYTES
        uint32_t len;
        if (!le(&len)) return fail("truncated BINBYTES");
        return string_op(len, Kind::bytes);
      }
      case 'C': {  // SHORT_BINBYTES
        uint8_t len;
        if (!le(&len)) return fail("truncated SHORT_BINBYTES");
        return string_op(len, Kind::bytes);
      }
      case '}':
      case ']':
      case ')': {  // EMPTY_DICT / EMPTY_LIST / EMPTY_TUPLE
        PyObject o;
        o.kind = op == '}' ? Kind::dict : op == ']' ? Kind::list : Kind::tuple;
        push_new(std::move(o));
        return Status::Ok();
      }
      case 'd':
      case 'l':
      case 't': {  // DICT / LIST / TUPLE from MARK
        PyObject o;
        o.kind = op == 'd' ? Kind::dict : op == 'l' ? Kind::list : Kind::tuple;
        SURE_RETURN_IF_ERROR(pop_mark(&o.items));
        if (op == 'd' && o.items.size() % 2) return fail("DICT with an odd number of items");
        push_new(std::move(o));
        return Status::Ok();
      }
      case 0x85:
      case 0x86:
      case 0x87: {  // TUPLE1..3
        PyObject o;
        o.kind = Kind::tuple;
        o.items.resize(op - 0x84);
        for (size_t k = o.items.size(); k-- > 0;) SURE_RETURN_IF_ERROR(pop(&o.items[k]));
        push_new(std::move(o));
        return Status::Ok();
      }
      case 's': {  // SETITEM
        uint32_t k, v, dict;
        SURE_RETURN_IF_ERROR(pop(&v));
        SURE_RETURN_IF_ERROR(pop(&k));
        SURE_RETURN_IF_ERROR(top(&dict));
        return setitems(dict, {k, v});
      }
      case 'u': {  // SETITEMS
        std::vector<uint32_t> kv;
        SURE_RETURN_IF_ERROR(pop_mark(&kv));
        uint32_t dict;
        SURE_RETURN_IF_ERROR(top(&dict));
        return setitems(dict, kv);
      }
      case 'a': {  // APPEND
        uint32_t v, list;
        SURE_RETURN_IF_ERROR(pop(&v));
        SURE_RETURN_IF_ERROR(top(&list));
        return appends(list, {v});
      }
      case 'e': {  // APPENDS
        std::vector<uint32_t> v;
        SURE_RETURN_IF_ERROR(pop_mark(&v));
        uint32_t list;
        SURE_RETURN_IF_ERROR(top(&list));
        return appends(list, v);
      }
      case 'b': {  // BUILD: a state dict's attributes (_metadata) or an opaque object's state, ignored
        uint32_t state, target;
        SURE_RETURN_IF_ERROR(pop(&state));
        SURE_RETURN_IF_ERROR(top(&target));
        if (!is(target, Kind::dict) && !is(target, Kind::opaque))
          return fail("BUILD on something other than a dict or an opaque object");
        return Status::Ok();
      }
      case 0x81:  // NEWOBJ
      case 0x92:  // NEWOBJ_EX
        return newobj(op == 0x92);
      case 'h': {  // BINGET
        uint8_t k;
        if (!le(&k)) return fail("truncated BINGET");
        return memo_get(k);
      }
      case 'j': {  // LONG_BINGET
        uint32_t k;
        if (!le(&k)) return fail("truncated LONG_BINGET");
        return memo_get(k);
      }
      case 'q': {  // BINPUT
        uint8_t k;
        if (!le(&k)) return fail("truncated BINPUT");
        return memo_put(k);
      }
      case 'r': {  // LONG_BINPUT
        uint32_t k;
        if (!le(&k)) return fail("truncated LONG_BINPUT");
        return memo_put(k);
      }
      case 0x94:
        return memo_put(memo_.size());  // MEMOIZE
      case 'c': {                       // GLOBAL
        std::string module, name;
        SURE_RETURN_IF_ERROR(line(&module));
        SURE_RETURN_IF_ERROR(line(&name));
        global(module, name);
        return Status::Ok();
      }
      case 0x93: {  // STACK_GLOBAL
        uint32_t name, module;
        SURE_RETURN_IF_ERROR(pop(&name));
        SURE_RETURN_IF_ERROR(pop(&module));
        if (!is(name, Kind::string) || !is(module, Kind::string))
          return fail("STACK_GLOBAL needs two strings");
        global(obj(module).s, obj(name).s);
        return Status::Ok();
      }
      case 'R':
        return reduce();
      case 'Q':
        return persid();
      default:
        return fail(strformat("unsupported or forbidden opcode 0x%02x", op));
    }
  }

  const uint8_t* d_;
  uint64_t n_, p_ = 0;
  Pickle* out_;
  std::vector<uint32_t> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, uint32_t> memo_;
  bool stopped_ = false;
  bool too_many_ = false;
  uint64_t bytes_ = 0;
  // A node of memo_ with its bucket and the allocator's overhead.
  static constexpr uint64_t kMemoEntryBytes = 64;
};

}  // namespace

Status parse_pickle(const uint8_t* data, uint64_t size, Pickle* out) {
  if (size > kMaxPickleBytes)
    return Status::Error(strformat("pickle is %llu bytes, more than the %llu-byte limit for a state dict",
                                   static_cast<unsigned long long>(size),
                                   static_cast<unsigned long long>(kMaxPickleBytes)));
  Pickle p;
  p.objects.reserve(static_cast<size_t>(std::min<uint64_t>(size / 8, 1 << 16)) + 16);
  Parser parser(data, size, &p);
  SURE_RETURN_IF_ERROR(parser.run());
  *out = std::move(p);
  return Status::Ok();
}

}  // namespace sure::wt
