// The viewer in a real browser: headless Chromium (Debian's chromium, no driver) loads the page of
// srd-server --http with four generated shapes, waits for the render, and the test reads what it
// drew: --dump-dom for the page's lists (the stored shapes, the match's extreme pairs, the hits)
// and data-rendered-ms, --screenshot for the pixels (not blank: hundreds of colours, a part of the
// stage not background). Skipped where chromium is absent. Real draw times are measured by
// tests/viewer_render_time.mjs, not here (virtual time; docs/viewer.md).

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/viewer_fixture.hpp"

namespace srd {
namespace {

std::string chromium_path() {
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (access(p, X_OK) == 0) return p;
  return "";
}

// Headless Chromium on `url`: the DOM to stdout (--dump-dom) and a screenshot to `png`, in one
// run. WebGL through SwiftShader (software), as on a machine without a GPU; virtual time lets the
// page's fetches and first frames finish before the dump.
test::CliRun chromium(const std::string& url, const std::string& png) {
  std::string command = "timeout 120 " + chromium_path() +
                        " --headless --no-sandbox --disable-gpu-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader"
                        " --no-first-run --disable-extensions --hide-scrollbars --window-size=1280,720"
                        " --virtual-time-budget=5000 --user-data-dir=" +
                        std::filesystem::temp_directory_path().string() + "/srd-viewer-chromium-" +
                        std::to_string(getpid()) + " --dump-dom --screenshot=" + png + " '" + url + "'";
  return test::run_command(command);
}

std::string body_attribute(const std::string& dom, const std::string& name) {
  std::smatch m;
  const std::regex body("<body([^>]*)>");
  if (!std::regex_search(dom, m, body)) return "";
  const std::string attributes = m[1];
  const std::regex attribute(name + "=\"([^\"]*)\"");
  return std::regex_search(attributes, m, attribute) ? std::string(m[1]) : "";
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// The screenshot's pixels through python3 (matplotlib reads PNG): "distinct non_background" —
// colours quantised to 5 bits a channel, and the fraction of the stage (left of the panel) that
// is not the white background.
std::pair<int, double> screenshot_pixels(const std::string& png) {
  const test::CliRun r = test::run_command(
      "/usr/bin/python3 -c \"import sys, numpy as np, matplotlib.image as m; a = (m.imread(sys.argv[1])[:, :, :3] * 255)"
      ".astype(int); s = a[40:, 220:900]; q = (s // 8); print(len(np.unique(q[..., 0] * 1024 + q[..., 1] * 32 + q[..., 2])), "
      "float((s.min(axis=2) < 235).mean()))\" " + png);
  if (r.exit_code != 0) return {-1, -1};
  std::istringstream in(r.out);
  int distinct = 0;
  double fraction = 0;
  in >> distinct >> fraction;
  return {distinct, fraction};
}

class ViewerBrowser : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (chromium_path().empty()) return;
    dir_ = new test::TempDir;
    server_ = new test::ViewerServer(test::start_viewer_server(
        {"--db", dir_->sub("db"), "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0", "--workers", "2", "--quiet"}));
    test::ingest_viewer_shapes(server_->grpc_address);
  }
  static void TearDownTestSuite() {
    if (!server_) return;
    EXPECT_EQ(test::stop_viewer_server(*server_), 0);
    delete server_;
    delete dir_;
  }
  void SetUp() override {
    if (chromium_path().empty()) GTEST_SKIP() << "chromium is absent (Debian: chromium)";
  }
  static std::string url(const std::string& query) { return "http://" + server_->http_address + "/" + query; }

  static test::TempDir* dir_;
  static test::ViewerServer* server_;
};
test::TempDir* ViewerBrowser::dir_ = nullptr;
test::ViewerServer* ViewerBrowser::server_ = nullptr;

TEST_F(ViewerBrowser, MatchViewListsTheShapesAndTheExtremePairs) {
  const std::string png = dir_->sub("match.png");
  const test::CliRun dom = chromium(url("?match=humanoid-0,humanoid-1"), png);
  ASSERT_EQ(dom.exit_code, 0) << dom.err.substr(0, 2000);
  EXPECT_EQ(body_attribute(dom.out, "data-state"), "rendered") << dom.out.substr(0, 4000);
  EXPECT_EQ(body_attribute(dom.out, "data-view"), "match");
  for (const std::string& id : test::viewer_shape_ids())
    EXPECT_NE(dom.out.find("data-shape=\"" + id + "\""), std::string::npos) << id;
  // The extreme pairs the page lists are the API's.
  const test::CliRun api = test::run_command("/usr/bin/python3 -c \"import json, urllib.request; m = json.load(urllib.request.urlopen('" +
                                             url("api/match?source=humanoid-0&target=humanoid-1") +
                                             "')); print(' '.join('%d,%d' % (s, t) for s, t in m['extreme']))\"");
  ASSERT_EQ(api.exit_code, 0) << api.err;
  std::istringstream pairs(api.out);
  int n = 0;
  for (std::string pair; pairs >> pair; ++n) EXPECT_NE(dom.out.find("data-pair=\"" + pair + "\""), std::string::npos) << pair;
  EXPECT_GE(n, 4);
  EXPECT_EQ(count(dom.out, "data-pair=\""), n);
  std::printf("match view drawn %s ms after navigation (virtual time)\n", body_attribute(dom.out, "data-rendered-ms").c_str());

  const auto [distinct, covered] = screenshot_pixels(png);
  ASSERT_GE(distinct, 0) << "python3 with numpy and matplotlib is needed to read the screenshot";
  std::printf("match screenshot: %d distinct colours, %.3f of the stage drawn\n", distinct, covered);
  EXPECT_GT(distinct, 200);  // shaded, coloured by position: hundreds of colours
  EXPECT_GT(covered, 0.05);
}

TEST_F(ViewerBrowser, RetrieveViewListsTheHits) {
  const std::string png = dir_->sub("retrieve.png");
  const test::CliRun dom = chromium(url("?retrieve=humanoid-0&chirality=any"), png);
  ASSERT_EQ(dom.exit_code, 0) << dom.err.substr(0, 2000);
  EXPECT_EQ(body_attribute(dom.out, "data-state"), "rendered") << dom.out.substr(0, 4000);
  EXPECT_EQ(body_attribute(dom.out, "data-view"), "retrieve");
  EXPECT_EQ(count(dom.out, "data-hit=\""), 3);
  for (const char* id : {"humanoid-1", "mirror-0", "sphere-0"})
    EXPECT_NE(dom.out.find(std::string("data-hit=\"") + id + "\""), std::string::npos) << id;
  EXPECT_NE(dom.out.find("aria-pressed=\"true\">any<"), std::string::npos);  // the chirality toggle
  const auto [distinct, covered] = screenshot_pixels(png);
  std::printf("retrieve screenshot: %d distinct colours, %.3f of the stage drawn\n", distinct, covered);
  EXPECT_GT(distinct, 200);
  EXPECT_GT(covered, 0.05);
}

}  // namespace
}  // namespace srd
