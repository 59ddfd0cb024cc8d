#include "surecore/io/ply_io.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include "surecore/io/atomic_file.h"

namespace sure::core {
namespace {

int type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double read_binary(const char* p, const std::string& t, bool swap) {
  char b[8];
  const int n = type_size(t);
  std::memcpy(b, p, n);
  if (swap)
    for (int k = 0; k < n / 2; ++k) std::swap(b[k], b[n - 1 - k]);
  if (t == "char" || t == "int8") return double(*reinterpret_cast<int8_t*>(b));
  if (t == "uchar" || t == "uint8") return double(*reinterpret_cast<uint8_t*>(b));
  int16_t i16;
  uint16_t u16;
  int32_t i32;
  uint32_t u32;
  float f;
  double d;
  if (t == "short" || t == "int16") return std::memcpy(&i16, b, 2), double(i16);
  if (t == "ushort" || t == "uint16") return std::memcpy(&u16, b, 2), double(u16);
  if (t == "int" || t == "int32") return std::memcpy(&i32, b, 4), double(i32);
  if (t == "uint" || t == "uint32") return std::memcpy(&u32, b, 4), double(u32);
  if (t == "float" || t == "float32") return std::memcpy(&f, b, 4), double(f);
  return std::memcpy(&d, b, 8), d;
}

// The header: the format, the vertex count and the vertex properties (type, name), and where the data
// starts.
struct PlyHeader {
  std::string format;
  long nvert = -1;
  std::vector<std::pair<std::string, std::string>> props;
  size_t data = 0;
};

// One header line after "ply": `format F 1.0` first and once, then comments, elements and their properties.
Status ParsePlyLine(const std::string& path, const std::string& line, bool* in_vertex, PlyHeader* h) {
  std::istringstream ls(line);
  std::string kw;
  ls >> kw;
  const auto bad = [&](const std::string& what) {
    return Status::Error(strformat("'%s': %s", path.c_str(), what.c_str()));
  };
  const std::string quoted = "'" + Printable(line) + "'";
  if (kw.empty() || kw == "comment" || kw == "obj_info") return Status::Ok();
  if (kw == "format") {
    std::string version, rest;
    if (!h->format.empty()) return bad("'format' given twice");
    if (!(ls >> h->format >> version) || (ls >> rest) || version != "1.0")
      return bad("PLY format line " + quoted +
                 " (expected 'format ascii|binary_little_endian|"
                 "binary_big_endian 1.0')");
    return Status::Ok();
  }
  if (h->format.empty()) return bad("'" + Printable(kw) + "' line before the PLY 'format' line");
  if (kw == "element") {
    std::string name, rest;
    long count = -1;
    if (!(ls >> name >> count) || count < 0 || (ls >> rest)) return bad("malformed element line " + quoted);
    *in_vertex = name == "vertex";
    if (name == "vertex" && h->nvert >= 0) return bad("two 'vertex' elements");
    if (name == "vertex") h->nvert = count;
    if (name != "vertex" && h->nvert < 0 && count > 0)
      return bad("element '" + Printable(name) + "' before the vertices is not supported");
    return Status::Ok();
  }
  if (kw != "property") return bad("unknown PLY header line " + quoted);
  if (!*in_vertex) return Status::Ok();
  std::string type, name, rest;
  ls >> type;
  if (type == "list") return bad("list property in the vertex element");
  if (type_size(type) == 0) return bad("unknown property type '" + Printable(type) + "'");
  if (!(ls >> name) || (ls >> rest)) return bad("malformed property line " + quoted);
  for (const auto& p : h->props)
    if (p.second == name) return bad("vertex property '" + Printable(name) + "' declared twice");
  h->props.emplace_back(type, name);
  return Status::Ok();
}

Status ParsePlyHeader(const std::string& path, const std::string& bytes, PlyHeader* h) {
  const size_t end = bytes.find("end_header");
  if ((bytes.rfind("ply\n", 0) != 0 && bytes.rfind("ply\r\n", 0) != 0) || end == std::string::npos)
    return Status::Error(strformat("'%s' is not a PLY file (no 'ply' magic or no end_header)", path.c_str()));
  h->data = bytes.find('\n', end);
  if (h->data == std::string::npos)
    return Status::Error(strformat("'%s': truncated PLY header", path.c_str()));
  ++h->data;
  std::istringstream hdr(bytes.substr(0, end));
  std::string line;
  std::getline(hdr, line);  // "ply"
  bool in_vertex = false;
  while (std::getline(hdr, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    SURE_CORE_RETURN_IF_ERROR(ParsePlyLine(path, line, &in_vertex, h));
  }
  const std::string& format = h->format;
  if (format.empty()) return Status::Error(strformat("'%s': no PLY 'format' line", path.c_str()));
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
    return Status::Error(strformat("'%s': unsupported PLY format '%s'", path.c_str(), format.c_str()));
  if (h->nvert < 0) return Status::Error(strformat("'%s': no vertex element", path.c_str()));
  return Status::Ok();
}

}  // namespace

Status ReadPly(const std::string& path, PointCloud* out) {
  std::string bytes;
  SURE_CORE_RETURN_IF_ERROR(ReadFileToString(path, &bytes));
  PlyHeader hd;
  SURE_CORE_RETURN_IF_ERROR(ParsePlyHeader(path, bytes, &hd));
  const std::string& format = hd.format;
  const long nvert = hd.nvert;
  const auto& props = hd.props;
  const size_t data = hd.data;
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1;
  for (int k = 0; k < int(props.size()); ++k) {
    const std::string& n = props[k].second;
    if (n == "x") ix = k;
    if (n == "y") iy = k;
    if (n == "z") iz = k;
    if (n == "red" || n == "r") ir = k;
    if (n == "green" || n == "g") ig = k;
    if (n == "blue" || n == "b") ib = k;
  }
  if (ix < 0 || iy < 0 || iz < 0)
    return Status::Error(strformat("'%s': vertices lack x, y or z", path.c_str()));
  const bool color = ir >= 0 && ig >= 0 && ib >= 0;
  // The declared count against the file, before any allocation: a binary vertex takes `stride` bytes, an
  // ASCII one at least 2 a property ("0 ").
  size_t stride = 0;
  for (const auto& p : props) stride += type_size(p.first);
  const size_t per_vertex = format == "ascii" ? 2 * props.size() : stride;
  const size_t have = bytes.size() - data;
  if (size_t(nvert) > (have + 1) / per_vertex)
    return Status::Error(strformat("'%s': truncated PLY (%zu bytes of vertex data for %ld declared vertices)",
                                   path.c_str(), have, nvert));
  PointCloud pc;
  pc.points.resize(nvert);
  if (color) pc.colors.resize(nvert);
  std::vector<double> v(props.size());
  auto store = [&](long k) -> Status {
    pc.points[k] = Eigen::Vector3d(v[ix], v[iy], v[iz]);
    if (!pc.points[k].allFinite())
      return Status::Error(strformat("'%s': vertex %ld has a non-finite coordinate", path.c_str(), k));
    if (color) pc.colors[k] = {uint8_t(v[ir]), uint8_t(v[ig]), uint8_t(v[ib])};
    return Status::Ok();
  };
  if (format == "ascii") {
    std::istringstream in(bytes.substr(data));
    for (long k = 0; k < nvert; ++k) {
      for (double& x : v)
        if (!(in >> x))
          return Status::Error(
              strformat("'%s': vertex %ld of %ld is missing or malformed", path.c_str(), k, nvert));
      SURE_CORE_RETURN_IF_ERROR(store(k));
    }
  } else {
    if (have < stride * size_t(nvert))
      return Status::Error(strformat("'%s': truncated PLY (%zu bytes of vertex data, expected %zu)",
                                     path.c_str(), bytes.size() - data, stride * size_t(nvert)));
    const bool swap = format == "binary_big_endian";
    for (long k = 0; k < nvert; ++k) {
      const char* p = bytes.data() + data + stride * size_t(k);
      for (size_t q = 0; q < props.size(); ++q) {
        v[q] = read_binary(p, props[q].first, swap);
        p += type_size(props[q].first);
      }
      SURE_CORE_RETURN_IF_ERROR(store(k));
    }
  }
  *out = std::move(pc);
  return Status::Ok();
}

Status WritePly(const std::string& path, const PointCloud& cloud, bool binary) {
  const bool color = !cloud.colors.empty();
  if (color && cloud.colors.size() != cloud.points.size())
    return Status::Error(strformat("PLY '%s': %zu colours for %zu points", path.c_str(), cloud.colors.size(),
                                   cloud.points.size()));
  std::string out = strformat(
      "ply\nformat %s 1.0\nelement vertex %zu\nproperty float x\nproperty float y\n"
      "property float z\n",
      binary ? "binary_little_endian" : "ascii", cloud.points.size());
  if (color) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "end_header\n";
  for (size_t k = 0; k < cloud.points.size(); ++k) {
    const Eigen::Vector3f p = cloud.points[k].cast<float>();
    if (binary) {
      out.append(reinterpret_cast<const char*>(p.data()), 3 * sizeof(float));
      if (color) out.append(reinterpret_cast<const char*>(cloud.colors[k].data()), 3);
    } else {
      out += color ? strformat("%.9g %.9g %.9g %d %d %d\n", p.x(), p.y(), p.z(), cloud.colors[k][0],
                               cloud.colors[k][1], cloud.colors[k][2])
                   : strformat("%.9g %.9g %.9g\n", p.x(), p.y(), p.z());
    }
  }
  return WriteFileAtomic(path, out);
}

}  // namespace sure::core
