// report.html: written by demo (and run / correct), self-contained, and rendered by a real browser (Debian's
// chromium, headless) with no console errors into a screenshot that is not blank. Skips the browser part
// with a SKIP line when chromium is not installed (.ci/test installs it).
#include <doctest/doctest.h>
#include <stb_image.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "tests/apps/app_runner.h"

using namespace sure::test;
using sure::json_parse;
using sure::JsonValue;

namespace {

std::string find_chromium() {
  for (const char* c : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
    if (std::filesystem::exists(c)) return c;
  return "";
}

}  // namespace

TEST_CASE("report.html: demo writes a self-contained page and chromium renders it without errors") {
  const auto dir = tmp_dir("report_html");
  const auto out = dir / "demo";
  const AppRun r = run_suremap("demo --frames 240 --quiet --out " + out.string(), dir / "demo");
  REQUIRE(r.exit_code == 0);
  const auto page = out / "report.html";
  CHECK(r.out.find("report: " + page.string()) != std::string::npos);
  const std::string html = slurp(page);
  REQUIRE(html.size() > 10000);
  // Self-contained: no URL to fetch, no external script, style or image.
  CHECK(html.find("http:") == std::string::npos);
  CHECK(html.find("https:") == std::string::npos);
  CHECK(html.find("src=\"data:image/png;base64,") != std::string::npos);
  CHECK(html.find("<svg class=\"plot\"") != std::string::npos);
  CHECK(html.find("<svg class=\"timeline\"") != std::string::npos);
  CHECK(html.find("ground truth") != std::string::npos);
  CHECK(html.find("id=\"cloud\"") != std::string::npos);

  const std::string chromium = find_chromium();
  if (chromium.empty()) {
    std::printf("SKIP: chromium not installed (apt-get install chromium); the browser check did not run\n");
    return;
  }
  // The flags: no sandbox (tests may run as root), software WebGL (SwiftShader), a private profile folder.
  const std::string flags =
      "--headless --no-sandbox --disable-gpu --use-angle=swiftshader "
      "--enable-unsafe-swiftshader --no-first-run --disable-extensions "
      "--user-data-dir=" +
      (dir / "profile").string() + " --window-size=1280,2400 ";
  const auto dom = dir / "dom.html", log = dir / "chromium.log";
  const std::string cmd1 =
      chromium + " " + flags + "--enable-logging=stderr --v=0 --virtual-time-budget=3000 " +
      "--dump-dom file://" + page.string() + " > " + dom.string() + " 2> " + log.string();
  REQUIRE(std::system(cmd1.c_str()) == 0);
  const std::string after = slurp(dom), console = slurp(log);
  CHECK(after.find("data-report=\"ok\"") != std::string::npos);  // the page's script ran to its end
  CHECK(after.find("data-errors=\"") == std::string::npos);      // window.onerror saw nothing
  // Console messages reach stderr as "...:CONSOLE(line)] message"; none may be an error.
  std::istringstream lines(console);
  for (std::string l; std::getline(lines, l);)
    if (l.find("CONSOLE") != std::string::npos) {
      CAPTURE(l);
      CHECK(l.find("ERROR") == std::string::npos);
      CHECK(l.find("Uncaught") == std::string::npos);
    }
  const size_t note = after.find("id=\"cloud-note\">");
  REQUIRE(note != std::string::npos);
  const std::string note_text = after.substr(note + 16, after.find('<', note + 16) - note - 16);
  std::printf("report.html point-cloud note: %s\n", note_text.c_str());
  CHECK(note_text.find("Loading") == std::string::npos);  // the script replaced it (preview drawn or why not)

  const auto shot = dir / "screenshot.png";
  std::filesystem::remove(shot);
  const std::string cmd2 = chromium + " " + flags +
                           "--virtual-time-budget=3000 --screenshot=" + shot.string() + " file://" +
                           page.string() + " > /dev/null 2>&1";
  REQUIRE(std::system(cmd2.c_str()) == 0);
  int w = 0, h = 0, c = 0;
  unsigned char* px = stbi_load(shot.string().c_str(), &w, &h, &c, 3);
  REQUIRE(px != nullptr);
  double sum = 0, sum2 = 0;
  long coloured = 0;  // pixels clearly not grey: the plotted lines and thumbnails
  const long n = static_cast<long>(w) * h;
  for (long i = 0; i < n; ++i) {
    const int r0 = px[3 * i], g0 = px[3 * i + 1], b0 = px[3 * i + 2];
    const double y = 0.299 * r0 + 0.587 * g0 + 0.114 * b0;
    sum += y, sum2 += y * y;
    coloured += std::max({r0, g0, b0}) - std::min({r0, g0, b0}) > 60;
  }
  stbi_image_free(px);
  const double mean = sum / n, var = sum2 / n - mean * mean;
  std::printf("report.html screenshot %dx%d: luminance mean %.1f, variance %.1f, %ld coloured pixels (%s)\n",
              w, h, mean, var, coloured, shot.string().c_str());
  CHECK(w == 1280);
  CHECK(var > 200.0);
  CHECK(coloured > 5000);
}
