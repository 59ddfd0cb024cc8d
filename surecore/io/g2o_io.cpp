#include "surecore/io/g2o_io.h"

#include <cmath>
#include <cstdlib>
#include <unordered_map>

#include "surecore/io/atomic_file.h"
#include "surecore/io/trajectory_io.h"

namespace sure::core {
namespace {

// Whitespace-separated tokens of one line (without the comment part).
std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  size_t i = 0;
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; };
  while (i < line.size()) {
    while (i < line.size() && space(line[i])) ++i;
    if (i >= line.size() || line[i] == '#') break;
    size_t j = i;
    while (j < line.size() && !space(line[j]) && line[j] != '#') ++j;
    out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_double(const std::string& tok, double* v) {
  char* end = nullptr;
  *v = std::strtod(tok.c_str(), &end);
  return end == tok.c_str() + tok.size() && std::isfinite(*v);  // an ERANGE underflow (a denormal) is finite
}

bool parse_id(const std::string& tok, long* v) {
  if (tok.empty() || tok.size() > 18) return false;
  for (char c : tok)
    if (c < '0' || c > '9') return false;
  *v = std::strtol(tok.c_str(), nullptr, 10);
  return true;
}

// Pose from x y z qx qy qz qw (tokens [first, first + 7)).
bool parse_pose(const std::vector<std::string>& t, size_t first, Eigen::Isometry3d* T, std::string* why) {
  double v[7];
  for (int k = 0; k < 7; ++k)
    if (!parse_double(t[first + k], &v[k])) {
      *why = "'" + t[first + k] + "' is not a finite number";
      return false;
    }
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  const double norm = q.norm();
  if (!(norm > 1e-6)) {
    *why = strformat("the quaternion (%g %g %g %g) has norm %g; expected a unit quaternion", v[3], v[4], v[5],
                     v[6], norm);
    return false;
  }
  *T = Eigen::Isometry3d::Identity();
  q.coeffs() /= norm;
  T->linear() = q.toRotationMatrix();
  T->translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  if (T->translation().lpNorm<Eigen::Infinity>() > kMaxPoseMetres) {
    *why = strformat("translation %g beyond %g m (not a pose of a scene)",
                     T->translation().lpNorm<Eigen::Infinity>(), kMaxPoseMetres);
    return false;
  }
  return true;
}

// The fields of an EDGE_SE3:QUAT line: vertex ids a, b, the measurement and the upper triangle of the 6×6
// information (row-major), mirrored.
bool parse_edge(const std::vector<std::string>& t, Se3Edge* e, long* a, long* b, std::string* why) {
  if (t.size() != 31) {
    *why = strformat(
        "EDGE_SE3:QUAT has %zu fields; expected 30 (i j, x y z qx qy qz qw, 21 information entries)",
        t.size() - 1);
    return false;
  }
  for (int n : {1, 2})
    if (!parse_id(t[n], n == 1 ? a : b)) {
      *why = "vertex id '" + t[n] + "' is not a non-negative integer";
      return false;
    }
  if (*a == *b) {
    *why = strformat("edge from vertex %ld to itself", *a);
    return false;
  }
  if (!parse_pose(t, 3, &e->i_T_j, why)) {
    *why = "edge measurement: " + *why;
    return false;
  }
  size_t k = 10;
  for (int r = 0; r < 6; ++r)
    for (int c = r; c < 6; ++c, ++k) {
      double v;
      if (!parse_double(t[k], &v)) {
        *why = "information entry '" + t[k] + "' is not a finite number";
        return false;
      }
      e->information(r, c) = e->information(c, r) = v;
    }
  return true;
}

}  // namespace

Status ParseG2o(const std::string& text, const std::string& name, G2oFile* out) {
  G2oFile f;
  std::unordered_map<long, int> node_of_id;
  struct PendingEdge {
    long a, b;
    int line;
  };
  std::vector<PendingEdge> pending;
  std::vector<long> fix_ids;
  std::vector<int> fix_lines;
  int line_no = 0;
  size_t pos = 0;
  auto fail = [&](const std::string& why) {
    return Status::Error(strformat("%s:%d: %s", name.c_str(), line_no, why.c_str()));
  };
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.find('\0') != std::string::npos) return fail("a NUL byte; expected a text line");
    const std::vector<std::string> t = split(line);
    if (t.empty()) continue;
    std::string why;
    if (t[0] == "VERTEX_SE3:QUAT") {
      if (t.size() != 9)
        return fail(
            strformat("VERTEX_SE3:QUAT has %zu fields; expected 8 (id x y z qx qy qz qw)", t.size() - 1));
      long id;
      if (!parse_id(t[1], &id)) return fail("vertex id '" + t[1] + "' is not a non-negative integer");
      Eigen::Isometry3d T;
      if (!parse_pose(t, 2, &T, &why)) return fail("vertex " + t[1] + ": " + why);
      if (!node_of_id.emplace(id, static_cast<int>(f.graph.nodes.size())).second)
        return fail(strformat("vertex id %ld appears twice", id));
      f.graph.nodes.push_back(T);
      f.vertex_id.push_back(id);
    } else if (t[0] == "EDGE_SE3:QUAT") {
      long a, b;
      Se3Edge e;
      if (!parse_edge(t, &e, &a, &b, &why)) return fail(why);
      f.graph.edges.push_back(e);
      pending.push_back({a, b, line_no});
    } else if (t[0] == "FIX") {
      if (t.size() < 2) return fail("FIX without a vertex id");
      for (size_t k = 1; k < t.size(); ++k) {
        long id;
        if (!parse_id(t[k], &id)) return fail("vertex id '" + t[k] + "' is not a non-negative integer");
        fix_ids.push_back(id);
        fix_lines.push_back(line_no);
      }
    } else {
      return fail("unsupported element '" + t[0] + "'; expected VERTEX_SE3:QUAT, EDGE_SE3:QUAT or FIX");
    }
  }
  for (size_t e = 0; e < pending.size(); ++e) {
    line_no = pending[e].line;
    const auto ia = node_of_id.find(pending[e].a), ib = node_of_id.find(pending[e].b);
    if (ia == node_of_id.end())
      return fail(strformat("edge to vertex %ld, which the file does not define", pending[e].a));
    if (ib == node_of_id.end())
      return fail(strformat("edge to vertex %ld, which the file does not define", pending[e].b));
    f.graph.edges[e].i = ia->second;
    f.graph.edges[e].j = ib->second;
    f.edge_line.push_back(pending[e].line);
  }
  if (f.graph.nodes.empty()) {
    line_no = std::max(line_no, 1);
    return fail("no VERTEX_SE3:QUAT in the file");
  }
  f.graph.fixed.assign(f.graph.nodes.size(), false);
  for (size_t k = 0; k < fix_ids.size(); ++k) {
    line_no = fix_lines[k];
    const auto it = node_of_id.find(fix_ids[k]);
    if (it == node_of_id.end())
      return fail(strformat("FIX of vertex %ld, which the file does not define", fix_ids[k]));
    f.graph.fixed[it->second] = true;
  }
  if (fix_ids.empty()) {
    size_t first = 0;
    for (size_t k = 1; k < f.vertex_id.size(); ++k)
      if (f.vertex_id[k] < f.vertex_id[first]) first = k;
    f.graph.fixed[first] = true;
  }
  *out = std::move(f);
  return Status::Ok();
}

Status ReadG2o(const std::string& path, G2oFile* out) {
  std::string bytes;
  SURE_CORE_RETURN_IF_ERROR(ReadFileToString(path, &bytes, kMaxTextBytes));
  return ParseG2o(bytes, path, out);
}

std::string FormatG2o(const G2oFile& f) {
  std::string s;
  auto pose = [&](const Eigen::Isometry3d& T) {
    const Eigen::Quaterniond q(T.linear());
    const Eigen::Vector3d t = T.translation();
    s += strformat(" %.17g %.17g %.17g %.17g %.17g %.17g %.17g", t.x(), t.y(), t.z(), q.x(), q.y(), q.z(),
                   q.w());
  };
  for (size_t k = 0; k < f.graph.nodes.size(); ++k) {
    s += strformat("VERTEX_SE3:QUAT %ld", f.vertex_id[k]);
    pose(f.graph.nodes[k]);
    s += '\n';
  }
  for (const Se3Edge& e : f.graph.edges) {
    s += strformat("EDGE_SE3:QUAT %ld %ld", f.vertex_id[e.i], f.vertex_id[e.j]);
    pose(e.i_T_j);
    for (int r = 0; r < 6; ++r)
      for (int c = r; c < 6; ++c) s += strformat(" %.17g", e.information(r, c));
    s += '\n';
  }
  for (size_t k = 0; k < f.graph.fixed.size(); ++k)
    if (f.graph.fixed[k]) s += strformat("FIX %ld\n", f.vertex_id[k]);
  return s;
}

Status WriteG2o(const std::string& path, const G2oFile& f) {
  return WriteFileAtomic(path, FormatG2o(f));
}

}  // namespace sure::core
