// suremap eval pgo: surecore's pose-graph optimiser (SE(3) mode) on a standard g2o benchmark graph.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "apps/command.h"
#include "apps/suremap/common/cli_util.h"
#include "surecore/io/g2o_io.h"
#include "surecore/pose_graph_se3.h"

namespace {

constexpr const char* kUsage =
    "usage: suremap eval pgo --g2o FILE [--objective chordal|g2o] [--init chordal|file] [--json]\n"
    "                        [--out OPT.g2o] [--max-iterations N]\n"
    "\n"
    "Optimises a 3D pose graph (VERTEX_SE3:QUAT, EDGE_SE3:QUAT) in SE(3), the first vertex (or the FIX "
    "ones)\n"
    "held, and prints the objective before and after, the iterations and the seconds (read + init + solve\n"
    "are timed separately; `seconds` is init + solve).\n"
    "  --objective  chordal (default): SE-Sync's F = sum k|Rj - Ri Rij|_F^2 + t|tj - ti - Ri tij|^2 with "
    "the\n"
    "               isotropic weights t = 3/tr(Ott^-1), k = 3/(2 tr(Orr^-1)); g2o: g2o's EdgeSE3 chi2 with "
    "the\n"
    "               full information matrix (one that is not positive definite: a warning naming the\n"
    "               edge, then its negative eigenvalues set to 0, the nearest positive semidefinite matrix)\n"
    "  --init       chordal (default): chordal relaxation (Carlone et al., ICRA 2015); file: the vertices\n"
    "  --json       one JSON object: objective, init, initial_objective, final_objective, iterations, "
    "seconds,\n"
    "               init_seconds, solve_seconds, poses, edges, projected_information (edges projected to\n"
    "               positive semidefinite), factorizations, status\n"
    "  --out        write the optimised graph (g2o; written to a temp file and renamed)\n";

// --objective g2o: each information matrix that is not positive definite is projected to the nearest
// positive semidefinite one (ProjectInformationToPsd), one warning line per edge, at most 10, then a count.
int warn_and_project(const std::string& path, sure::core::G2oFile* file) {
  const auto bad = sure::core::ProjectInformationToPsd(&file->graph);
  constexpr size_t kMaxLines = 10;
  for (size_t k = 0; k < std::min(bad.size(), kMaxLines); ++k) {
    const sure::core::Se3Edge& e = file->graph.edges[bad[k].edge];
    std::fprintf(stderr,
                 "suremap eval pgo: warning: %s:%d: edge %ld -> %ld: the information matrix is not positive "
                 "definite (smallest eigenvalue %.3g); its negative eigenvalues are set to 0\n",
                 path.c_str(), file->edge_line[bad[k].edge], file->vertex_id[e.i], file->vertex_id[e.j],
                 bad[k].min_eigenvalue);
  }
  if (bad.size() > kMaxLines)
    std::fprintf(stderr,
                 "suremap eval pgo: warning: %s: %zu more edges whose information matrix is not positive "
                 "definite, projected the same way\n",
                 path.c_str(), bad.size() - kMaxLines);
  return static_cast<int>(bad.size());
}

int run(int argc, char** argv) {
  using namespace sure::core;
  sure::cli::Args args(argc, argv);
  if (args.flag("help") || args.flag("h")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const std::string path = args.get("g2o"), objective_s = args.get("objective", "chordal");
  const std::string init_s = args.get("init", "chordal"), out_path = args.get("out");
  const std::string iters_s = args.get("max-iterations", "100");
  const bool json = args.flag("json");
  auto usage_error = [](const std::string& msg) {
    std::fprintf(stderr, "suremap eval pgo: %s (see --help)\n", msg.c_str());
    return 2;
  };
  if (const std::string left = args.leftover(); !left.empty()) return usage_error(left);
  if (path.empty()) return usage_error("--g2o FILE is required");
  if (objective_s != "chordal" && objective_s != "g2o")
    return usage_error("--objective expects chordal or g2o");
  if (init_s != "chordal" && init_s != "file") return usage_error("--init expects chordal or file");
  char* end = nullptr;
  const long max_iters = std::strtol(iters_s.c_str(), &end, 10);
  if (*end != '\0' || max_iters < 1 || max_iters > 100000)
    return usage_error("--max-iterations expects an integer in [1, 100000]");
  const Se3Objective objective = objective_s == "g2o" ? Se3Objective::kG2o : Se3Objective::kChordal;
  if (!out_path.empty())
    if (const auto st = sure::app::CheckOutputFile(out_path, "--out"); !st.ok())
      return usage_error(st.message());

  G2oFile file;
  if (Status st = ReadG2o(path, &file); !st.ok()) {
    std::fprintf(stderr, "suremap eval pgo: %s\n", st.message().c_str());
    return 2;
  }
  const int projected = objective == Se3Objective::kG2o ? warn_and_project(path, &file) : 0;
  int bad_edge = -1;
  if (Status st = ValidateSe3Graph(file.graph, objective, &bad_edge); !st.ok()) {
    if (bad_edge >= 0 && bad_edge < static_cast<int>(file.edge_line.size()))
      std::fprintf(stderr, "suremap eval pgo: %s:%d: %s\n", path.c_str(), file.edge_line[bad_edge],
                   st.message().c_str());
    else
      std::fprintf(stderr, "suremap eval pgo: %s: %s\n", path.c_str(), st.message().c_str());
    return 2;
  }
  const std::vector<bool>& fixed = file.graph.fixed;
  const size_t free_nodes = fixed.empty()
                                ? file.graph.nodes.size() - std::min<size_t>(1, file.graph.nodes.size())
                                : static_cast<size_t>(std::count(fixed.begin(), fixed.end(), false));
  if (free_nodes == 0) {
    std::fprintf(stderr, "suremap eval pgo: %s: no vertex is free to optimise (%zu vertices, all fixed)\n",
                 path.c_str(), file.graph.nodes.size());
    return 2;
  }
  const double file_objective = ObjectiveValue(file.graph, objective);
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  if (init_s == "chordal")
    if (Status st = ChordalInitialization(&file.graph); !st.ok()) {
      std::fprintf(stderr, "suremap eval pgo: %s: %s\n", path.c_str(), st.message().c_str());
      return 2;
    }
  const auto t1 = Clock::now();
  PgoConfig cfg;
  cfg.max_iterations = static_cast<int>(max_iters);
  cfg.function_tolerance = 1e-10;
  cfg.step_tolerance = 1e-10;
  cfg.reuse_factorization_below = 1e-4;  // chord steps near the optimum (block_lm.h)
  const PgoSummary sum = OptimizeSe3(&file.graph, objective, cfg);
  const auto t2 = Clock::now();
  if (!sum.ok()) {
    std::fprintf(stderr, "suremap eval pgo: %s: %s\n", path.c_str(), sum.message.c_str());
    return 1;
  }
  const double init_s_time = std::chrono::duration<double>(t1 - t0).count();
  const double solve_s = std::chrono::duration<double>(t2 - t1).count();
  if (!out_path.empty())
    if (Status st = WriteG2o(out_path, file); !st.ok()) {
      std::fprintf(stderr, "suremap eval pgo: %s\n", st.message().c_str());
      return 1;
    }
  if (json)
    std::printf(
        "{\"objective\": \"%s\", \"init\": \"%s\", \"file_objective\": %.17g, \"initial_objective\": %.17g, "
        "\"final_objective\": %.17g, \"iterations\": %d, \"seconds\": %.6f, \"init_seconds\": %.6f, "
        "\"solve_seconds\": %.6f, \"poses\": %zu, \"edges\": %zu, \"projected_information\": %d, "
        "\"factorizations\": %d, \"status\": \"%s\"}\n",
        objective_s.c_str(), init_s.c_str(), file_objective, sum.initial_cost, sum.final_cost, sum.iterations,
        init_s_time + solve_s, init_s_time, solve_s, file.graph.nodes.size(), file.graph.edges.size(),
        projected, sum.factorizations, ToString(sum.status));
  else
    std::printf(
        "%s: %zu poses, %zu edges, objective %s\n  at the file's vertices  %.10g\n  after --init %-10s "
        "%.10g\n"
        "  optimised               %.10g  (%d iterations, %s)\n  seconds                 %.4f (init %.4f, "
        "solve %.4f)\n",
        path.c_str(), file.graph.nodes.size(), file.graph.edges.size(), objective_s.c_str(), file_objective,
        init_s.c_str(), sum.initial_cost, sum.final_cost, sum.iterations, sum.message.c_str(),
        init_s_time + solve_s, init_s_time, solve_s);
  return 0;
}

const sure::cli::Command kCmd{"eval pgo", "Optimise a g2o pose graph (SE(3)); objective before/after, time",
                              run};

}  // namespace
