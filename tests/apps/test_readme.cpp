// Keeps README.md true to the programs: every `suremap …` / `surew …` command it shows, and every option it
// names, is checked against that command's --help, and the fenced shell commands that need no model are run.
//
// What counts as naming an option (an option is `--name`):
// - a command: a code span or a fenced line holding a `suremap` / `surew` token (`build/bin/suremap`,
//   `./suremap` too); the words after it that form a command of the tool's --help (`run`, `eval ate`, or a
//   group such as `eval`) choose the --help page, and every `--name` after them must appear on it;
// - a code span that starts with `--` (e.g. `--kv-window k` in an options table): checked against every
//   command named in code spans of the current heading (`### \`suremap run\``); under a heading naming none
//   it is an error, as is a `--name` in plain text or in a code span that names no command.
// Fenced ```sh lines are split at `&&`, `;` and ` | `; a `bash .ci/NAME` part must name an existing script,
// and a part that is a whole `build/bin/…` command of a model-free command (demo, eval, bench surecore, or
// only --help / --version) is run in a scratch folder, `../shared` read as SURE_SHARED_DIR, and must exit 0.
// Also: README.md has at most 300 lines, and neither it nor docs/**/*.md holds a date (YYYY-MM-DD) or "UTC".
#include <doctest/doctest.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tests/apps/app_runner.h"

namespace fs = std::filesystem;
using sure::test::AppRun;

namespace {

fs::path source_dir() {
  return SURE_SOURCE_DIR;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::vector<std::string> split_ws(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

std::vector<std::string> options_in(const std::string& s) {
  static const std::regex opt(R"((^|[^A-Za-z0-9_-])(--[a-z0-9][a-z0-9-]*))");
  std::vector<std::string> out;
  for (auto it = std::sregex_iterator(s.begin(), s.end(), opt); it != std::sregex_iterator(); ++it)
    out.push_back((*it)[2]);
  return out;
}

// A command as the README writes it: the tool, its command words ("" for the tool alone), the options after
// them and whether it is a whole shell command the test may run.
struct Named {
  std::string tool, words;
  std::vector<std::string> options;
  int line = 0;
  std::string text;
};

// The programs' side: each tool's commands and groups (from `TOOL --help`) and each page's text.
class HelpPages {
 public:
  explicit HelpPages(fs::path scratch) : scratch_(std::move(scratch)) {}
  // The --help text of `tool words`, "" when it does not exit 0.
  const std::string& page(const std::string& tool, const std::string& words) {
    const std::string key = tool + " " + words;
    auto it = pages_.find(key);
    if (it != pages_.end()) return it->second;
    const AppRun r = sure::test::run_tool(tool, words + " --help", scratch_ / "help");
    return pages_[key] = r.exit_code == 0 ? r.out : std::string();
  }

  // The command names of a tool: "run", "eval ate", ... and the groups "eval", "bench".
  const std::set<std::string>& commands(const std::string& tool) {
    auto it = commands_.find(tool);
    if (it != commands_.end()) return it->second;
    std::set<std::string>& names = commands_[tool];
    static const std::regex row(R"(^  ([a-z]+(?: [a-z]+)?)  +\S)");
    std::istringstream in(page(tool, ""));
    for (std::string l; std::getline(in, l);) {
      std::smatch m;
      if (!std::regex_search(l, m, row)) continue;
      names.insert(m[1]);
      if (const auto sp = m[1].str().find(' '); sp != std::string::npos)
        names.insert(m[1].str().substr(0, sp));
    }
    return names;
  }

  bool has_option(const std::string& tool, const std::string& words, const std::string& opt) {
    if (opt == "--help" || opt == "--version") return true;
    const std::string& p = page(tool, words);
    for (size_t at = p.find(opt); at != std::string::npos; at = p.find(opt, at + 1)) {
      const size_t end = at + opt.size();
      const bool left_ok =
          at == 0 || !(std::isalnum(static_cast<unsigned char>(p[at - 1])) || p[at - 1] == '-');
      const bool right_ok = end == p.size() || !(std::isalnum(static_cast<unsigned char>(p[end])) ||
                                                 p[end] == '-' || p[end] == '_');
      if (left_ok && right_ok) return true;
    }
    return false;
  }

 private:
  fs::path scratch_;
  std::map<std::string, std::string> pages_;
  std::map<std::string, std::set<std::string>> commands_;
};

// Finds the suremap / surew command in a piece of shell or code text; false when there is none.
bool find_command(const std::string& text, HelpPages& help, Named* out) {
  const auto tokens = split_ws(text);
  for (size_t i = 0; i < tokens.size(); ++i) {
    const std::string base = fs::path(tokens[i]).filename().string();
    if (base != "suremap" && base != "surew") continue;
    out->tool = base;
    out->words.clear();
    const auto& names = help.commands(base);
    size_t used = 0;
    if (i + 2 < tokens.size() && names.count(tokens[i + 1] + " " + tokens[i + 2]))
      used = 2;
    else if (i + 1 < tokens.size() && names.count(tokens[i + 1]))
      used = 1;
    for (size_t k = 1; k <= used; ++k) out->words += (k > 1 ? " " : "") + tokens[i + k];
    std::string rest;
    for (size_t k = i + 1 + used; k < tokens.size(); ++k) rest += tokens[k] + " ";
    out->options = options_in(rest);
    out->text = trim(text);
    return true;
  }
  return false;
}

struct Report {
  std::vector<std::string> problems;
  int commands = 0, options_checked = 0, ran = 0, skipped = 0;
};

// Whether the test runs a fenced command: a model-free command line of its own.
bool runnable(const Named& c) {
  static const std::set<std::string> free = {"demo", "eval ate", "eval pgo", "eval recon", "bench surecore"};
  if (c.tool == "suremap" && free.count(c.words)) return true;
  if (c.words.empty()) {
    for (const auto& o : c.options)
      if (o != "--help" && o != "--version") return false;
    return true;
  }
  return false;
}

AppRun run_shell(const std::string& cmd, const fs::path& dir) {
  const fs::path o = dir / "cmd.stdout", e = dir / "cmd.stderr";
  const std::string full =
      "cd '" + dir.string() + "' && " + cmd + " > '" + o.string() + "' 2> '" + e.string() + "'";
  AppRun r;
  const int st = std::system(full.c_str());
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.out = sure::test::slurp(o);
  r.err = sure::test::slurp(e);
  return r;
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

// Checks a README text; with `run` set, also runs its model-free fenced commands under `scratch`.
Report check_readme(const std::string& readme, HelpPages& help, const fs::path& scratch, bool run) {
  Report rep;
  auto problem = [&](int line, const std::string& what) {
    rep.problems.push_back("README.md:" + std::to_string(line) + ": " + what);
  };
  auto check = [&](const Named& c, const std::string& tool, const std::string& words) {
    const std::string name = tool + (words.empty() ? "" : " " + words);
    if (help.page(tool, words).empty()) {
      problem(c.line, "`" + name + " --help` failed (named by: " + c.text + ")");
      return;
    }
    for (const auto& o : c.options) {
      ++rep.options_checked;
      if (!help.has_option(tool, words, o))
        problem(c.line, "`" + o + "` is not an option of `" + name + "` (its --help does not list it)");
    }
  };

  std::istringstream in(readme);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);

  std::vector<Named> heading_commands;
  bool fenced = false;
  std::string lang;
  static const std::regex span(R"(`([^`]+)`)");
  for (size_t i = 0; i < lines.size(); ++i) {
    const int ln = static_cast<int>(i) + 1;
    const std::string t = trim(lines[i]);
    if (t.rfind("```", 0) == 0) {
      fenced = !fenced;
      lang = fenced ? trim(t.substr(3)) : "";
      continue;
    }
    if (fenced) {
      std::string cmd = lines[i];
      while (!cmd.empty() && cmd.back() == '\\' && i + 1 < lines.size()) cmd.pop_back(), cmd += lines[++i];
      cmd = std::regex_replace(cmd, std::regex(R"((^|\s)#.*$)"), "");
      const bool shell = lang == "sh";
      const auto parts_of = [&](const std::string& s) {
        std::vector<std::string> parts;
        std::string rest = s;
        static const std::regex sep(R"(&&|;|\s\|\s)");
        std::smatch m;
        while (std::regex_search(rest, m, sep)) {
          parts.push_back(m.prefix());
          rest = m.suffix();
        }
        parts.push_back(rest);
        return parts;
      };
      const auto parts = parts_of(cmd);
      for (const auto& part : parts) {
        Named c;
        c.line = ln;
        const std::string p = trim(part);
        if (shell && p.rfind("bash ", 0) == 0) {
          const auto w = split_ws(p);
          if (w.size() < 2 || !fs::exists(source_dir() / w[1]))
            problem(ln, "no script " + (w.size() > 1 ? w[1] : p));
          continue;
        }
        if (!find_command(p, help, &c)) continue;
        ++rep.commands;
        check(c, c.tool, c.words);
        const bool piped = std::regex_search(cmd, std::regex(R"(\s\|\s)"));
        if (!(shell && run && !piped && p.rfind("build/bin/", 0) == 0 && runnable(c))) continue;
        if (p.find("../shared") != std::string::npos && !fs::exists(sure::test::shared_dir())) {
          ++rep.skipped;
          std::printf("SKIP: README.md:%d needs %s\n", ln, sure::test::shared_dir().string().c_str());
          continue;
        }
        std::string shell_cmd = replace_all(p, "build/bin/", (sure::test::bin_dir() / "").string());
        shell_cmd = replace_all(shell_cmd, "../shared", sure::test::shared_dir().string());
        const fs::path dir = scratch / ("line" + std::to_string(ln));
        fs::remove_all(dir);
        fs::create_directories(dir);
        const AppRun r = run_shell(shell_cmd, dir);
        ++rep.ran;
        if (r.exit_code != 0)
          problem(ln, "`" + p + "` exited " + std::to_string(r.exit_code) + ": " + r.err.substr(0, 300));
      }
      continue;
    }
    // Outside fences: headings set the context; code spans are commands or options of that context.
    std::vector<std::pair<std::string, bool>> spans;  // content, is code
    {
      std::string text = lines[i];
      std::smatch m;
      std::string prose;
      while (std::regex_search(text, m, span)) {
        prose += m.prefix().str() + " ";
        spans.push_back({replace_all(m[1].str(), "\\|", "|"), true});
        text = m.suffix();
      }
      prose += text;
      if (!options_in(prose).empty()) problem(ln, "an option outside code: " + options_in(prose)[0]);
    }
    const bool heading = t.rfind("#", 0) == 0;
    if (heading) heading_commands.clear();
    for (const auto& [s, code] : spans) {
      Named c;
      c.line = ln;
      if (find_command(s, help, &c)) {
        ++rep.commands;
        check(c, c.tool, c.words);
        if (heading) heading_commands.push_back(c);
        continue;
      }
      const auto opts = options_in(s);
      const bool generic = std::all_of(opts.begin(), opts.end(), [](const std::string& o) {
        return o == "--help" || o == "--version";  // every command has them
      });
      if (opts.empty() || generic) continue;
      if (trim(s).rfind("--", 0) != 0 || heading_commands.empty()) {
        problem(ln, "`" + s +
                        "` names an option but no suremap / surew command (write the command, or put it " +
                        "under a heading that names one)");
        continue;
      }
      c.options = opts;
      c.text = s;
      for (const auto& h : heading_commands) check(c, h.tool, h.words);
    }
  }
  return rep;
}

std::string read_text(const fs::path& p) {
  return sure::test::slurp(p);
}

std::string report_text(const Report& r) {
  std::string s;
  for (const auto& p : r.problems) s += p + "\n";
  return s;
}

}  // namespace

TEST_CASE("README.md: every suremap / surew option it names is in --help, and its model-free commands run") {
  const fs::path readme = source_dir() / "README.md";
  REQUIRE(fs::exists(readme));
  const std::string text = read_text(readme);
  const fs::path scratch = sure::test::tmp_dir("readme");
  HelpPages help(scratch);
  REQUIRE_FALSE(help.commands("suremap").empty());
  REQUIRE_FALSE(help.commands("surew").empty());
  const Report r = check_readme(text, help, scratch, true);
  INFO(report_text(r));
  CHECK(r.problems.empty());
  MESSAGE("README.md: " << r.commands << " commands, " << r.options_checked
                        << " options checked against --help, " << r.ran << " fenced commands run, "
                        << r.skipped << " skipped");
  // The parse must find the README's commands (a broken parse would check nothing and pass).
  CHECK(r.commands >= 30);
  CHECK(r.options_checked >= 100);
  CHECK(r.ran + r.skipped >= 3);
}

TEST_CASE("README.md: an option the programs do not have is reported") {
  const fs::path scratch = sure::test::tmp_dir("readme-bad");
  HelpPages help(scratch);
  const std::string bad =
      "# T\n\n### `suremap run`\n\n| x | `--kv-window k`, `--no-such-option` |\n\n```sh\n"
      "build/bin/suremap demo --frames 40 --bogus-flag\nbuild/bin/surew convert a b --dtype q8 "
      "--nope\n```\n\n"
      "## Other\n\nUse `--orphan` or --plain here.\n";
  const Report r = check_readme(bad, help, scratch, false);
  const std::string all = report_text(r);
  INFO(all);
  CHECK(all.find("`--no-such-option` is not an option of `suremap run`") != std::string::npos);
  CHECK(all.find("`--bogus-flag` is not an option of `suremap demo`") != std::string::npos);
  CHECK(all.find("`--nope` is not an option of `surew convert`") != std::string::npos);
  CHECK(all.find("`--orphan` names an option but no suremap / surew command") != std::string::npos);
  CHECK(all.find("an option outside code: --plain") != std::string::npos);
  CHECK(all.find("--kv-window") == std::string::npos);
  CHECK(all.find("--frames") == std::string::npos);
  CHECK(r.problems.size() == 5);
}

TEST_CASE("README.md is at most 300 lines; README and docs/ hold no dated notes") {
  const std::string readme = read_text(source_dir() / "README.md");
  CHECK(sure::test::count_lines(readme) <= 300);
  const std::regex dated(R"(\b20[0-9]{2}-[01][0-9]-[0-3][0-9]\b|\bUTC\b)");
  std::vector<fs::path> files = {source_dir() / "README.md"};
  for (const auto& e : fs::recursive_directory_iterator(source_dir() / "docs"))
    if (e.path().extension() == ".md") files.push_back(e.path());
  for (const auto& f : files) {
    std::istringstream in(read_text(f));
    int n = 0;
    for (std::string l; std::getline(in, l);) {
      ++n;
      CHECK_MESSAGE(!std::regex_search(l, dated), f.string() << ":" << n << ": a date or UTC time: " << l);
    }
  }
}
