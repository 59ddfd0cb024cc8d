// g2o pose-graph files, 3D only: `VERTEX_SE3:QUAT id x y z qx qy qz qw`, `EDGE_SE3:QUAT i j x y z qx qy qz
// qw`
// + the 21 upper-triangular entries of the 6×6 information matrix (order x, y, z, rx, ry, rz), `FIX id…`;
// blank lines and `#` comments are skipped. Anything else is an error naming the file, the line and the
// problem (an unknown tag, a missing or extra field, a token that is not a finite number, a zero quaternion,
// a duplicate vertex id, an edge to an unknown vertex or to itself).
#pragma once

#include <string>
#include <vector>

#include "surecore/pose_graph_se3.h"
#include "surecore/status.h"

namespace sure::core {

struct G2oFile {
  Se3Graph graph;               // nodes in file order, edges in file order; fixed from FIX lines, else the
                                // vertex with the smallest id
  std::vector<long> vertex_id;  // the file's id of each node
  std::vector<int> edge_line;   // line number of each edge (for messages)
};

Status ParseG2o(const std::string& text, const std::string& name, G2oFile* out);
Status ReadG2o(const std::string& path, G2oFile* out);
// Same layout as read (vertices, then edges, then FIX), %.17g; written to a temp file and renamed.
std::string FormatG2o(const G2oFile& file);
Status WriteG2o(const std::string& path, const G2oFile& file);

}  // namespace sure::core
