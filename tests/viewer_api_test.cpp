// The viewer's JSON API (server/http_api.hpp) on a real srd-server --http 127.0.0.1:0 with four
// generated shapes: the page is served, every endpoint answers what the gRPC calls answer (the
// same service code), bad parameters are 400s with a reason, unknown ids 404s, tokens apply, a
// plaintext listen beyond loopback is refused. The match latency over HTTP beside the Match RPC's
// is printed (measured, not asserted).

#include <chrono>
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/convert.hpp"
#include "tests/test_certificates.hpp"
#include "tests/viewer_fixture.hpp"

// Last: <resolv.h>, which it includes, defines the macro _res, a name Eigen's templates use.
#include <httplib.h>

namespace srd {
namespace {

using json = nlohmann::json;

class ViewerApi : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    server_ = new test::ViewerServer(test::start_viewer_server(
        {"--db", dir_->sub("db"), "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0", "--workers", "2", "--quiet"}));
    test::ingest_viewer_shapes(server_->grpc_address);
  }
  static void TearDownTestSuite() {
    if (server_) {  // null when SetUpTestSuite threw (under TSan: a server that stopped on a report)
      EXPECT_EQ(test::stop_viewer_server(*server_), 0);
    }
    delete server_;
    delete dir_;
  }

  static httplib::Client client() {
    httplib::Client c("127.0.0.1", server_->http_port);
    c.set_read_timeout(120, 0);
    return c;
  }
  // GET `path`: the status and the body parsed as JSON (an error's {"error": ...} too).
  static std::pair<int, json> get_json(const std::string& path) {
    auto result = client().Get(path);
    if (!result) throw std::runtime_error("GET " + path + " failed");
    EXPECT_EQ(result->get_header_value("Content-Type"), "application/json; charset=utf-8") << path;
    return {result->status, json::parse(result->body)};
  }

  static test::TempDir* dir_;
  static test::ViewerServer* server_;
};
test::TempDir* ViewerApi::dir_ = nullptr;
test::ViewerServer* ViewerApi::server_ = nullptr;

TEST_F(ViewerApi, ServesThePageAndItsBundle) {
  auto page = client().Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_EQ(page->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(page->body.find("<!doctype html>"), std::string::npos);
  EXPECT_NE(page->body.find("<script type=\"module\" src=\"/viewer.js\">"), std::string::npos);
  EXPECT_EQ(client().Get("/?match=humanoid-0,humanoid-1")->body, page->body);  // deep links: the same page
  auto script = client().Get("/viewer.js");  // the page's code and three.js, bundled and minified
  ASSERT_TRUE(script);
  EXPECT_EQ(script->status, 200);
  EXPECT_EQ(script->get_header_value("Content-Type"), "application/javascript; charset=utf-8");
  EXPECT_GT(script->body.size(), 200000u);
  EXPECT_NE(script->body.find("Three.js Authors"), std::string::npos);  // three's licence, kept
  EXPECT_EQ(script->body.find("from\"three\""), std::string::npos);     // no import left to resolve
  EXPECT_EQ(client().Get("/viewer.css")->status, 200);
  EXPECT_EQ(client().Get("/nothing.js")->status, 404);
}

TEST_F(ViewerApi, ShapesListsTheStoredShapesAsListDoes) {
  const auto [status, body] = get_json("/api/shapes");
  ASSERT_EQ(status, 200);
  EXPECT_EQ(body["total"], 4);
  std::vector<std::string> ids;
  for (const auto& s : body["shapes"]) {
    ids.push_back(s["id"]);
    EXPECT_GT(s["num_vertices"].get<int>(), 100);
    EXPECT_TRUE(s["has_dense_data"].get<bool>());
  }
  std::vector<std::string> expected = test::viewer_shape_ids();
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(ids, expected);  // id order, as List answers
}

TEST_F(ViewerApi, ShapeHasItsSummaryAndExtremePoints) {
  auto stub = test::stub_for(server_->grpc_address);
  v1::GetRequest request;
  request.set_id("humanoid-0");
  request.set_include_features(true);
  v1::GetResponse rpc;
  ASSERT_TRUE(stub->Get(test::context().get(), request, &rpc).ok());
  const auto [status, body] = get_json("/api/shapes/humanoid-0");
  ASSERT_EQ(status, 200);
  EXPECT_EQ(body["summary"]["num_vertices"], rpc.record().summary().num_vertices());
  const v1::ShapeFeatures& f = rpc.record().features();
  ASSERT_EQ(body["extreme"].size(), static_cast<std::size_t>(f.extreme_size()));
  ASSERT_GE(f.extreme_size(), 4);
  const std::vector<int> input_vertex = server::input_vertices(f);
  for (int i = 0; i < f.extreme_size(); ++i) {
    const int prepared = f.sparse(f.extreme(i));
    EXPECT_EQ(body["extreme"][i]["prepared_vertex"], prepared);
    EXPECT_EQ(body["extreme"][i]["input_vertex"], input_vertex.at(static_cast<size_t>(prepared)));
  }
  EXPECT_EQ(body["tuple_srd_bins"], f.tuple_srd_bins());
}

TEST_F(ViewerApi, MeshIsTheStoredNormalisedMeshWithItsInputIds) {
  auto r = client().Get("/api/shapes/humanoid-1/mesh");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/octet-stream");
  const std::string& b = r->body;
  ASSERT_GE(b.size(), 16u);
  uint32_t header[4];
  std::memcpy(header, b.data(), 16);
  EXPECT_EQ(std::string(b.data(), 4), "SRDM");
  EXPECT_EQ(header[1], 1u);
  const uint32_t nv = header[2], nf = header[3];
  const auto [status, shape] = get_json("/api/shapes/humanoid-1");
  EXPECT_EQ(nv, shape["summary"]["num_vertices"].get<uint32_t>());
  EXPECT_EQ(nf, shape["summary"]["num_faces"].get<uint32_t>());
  ASSERT_EQ(b.size(), 16 + 12 * nv + 12 * nf + 4 * nv);
  std::vector<float> x(3 * nv);
  std::memcpy(x.data(), b.data() + 16, 12 * nv);
  std::vector<uint32_t> faces(3 * nf);
  std::memcpy(faces.data(), b.data() + 16 + 12 * nv, 12 * nf);
  std::vector<int32_t> input(nv);
  std::memcpy(input.data(), b.data() + 16 + 12 * nv + 12 * nf, 4 * nv);
  EXPECT_LT(*std::max_element(faces.begin(), faces.end()), nv);
  const int num_input = shape["summary"]["num_input_vertices"];
  for (int32_t i : input) ASSERT_TRUE(i >= 0 && i < num_input);
  // Normalised: centred, area-1 units (docs/design.md §1), so the extent is of order 1.
  double mean = 0, extent = 0;
  for (uint32_t i = 0; i < nv; ++i) mean += x[3 * i + 2] / nv;
  for (float v : x) extent = std::max(extent, std::abs(static_cast<double>(v)));
  EXPECT_LT(std::abs(mean), 0.2);
  EXPECT_GT(extent, 0.1);
  EXPECT_LT(extent, 3.0);
  // The JSON form: the same numbers.
  const auto [js, mesh] = get_json("/api/shapes/humanoid-1/mesh?format=json");
  ASSERT_EQ(js, 200);
  EXPECT_EQ(mesh["num_vertices"], nv);
  EXPECT_EQ(mesh["positions"][7].get<float>(), x[7]);
  EXPECT_EQ(mesh["faces"][5].get<uint32_t>(), faces[5]);
  EXPECT_EQ(mesh["input_vertex"][nv - 1].get<int>(), input[nv - 1]);
}

TEST_F(ViewerApi, MatchIsTheMatchRpcsAnswer) {
  auto stub = test::stub_for(server_->grpc_address);
  for (const char* chirality : {"same", "any"}) {
    v1::MatchRequest request;
    request.mutable_source()->set_id("humanoid-0");
    request.mutable_target()->set_id("humanoid-1");
    request.set_dense(true);
    request.set_chirality(std::string(chirality) == "any" ? v1::CHIRALITY_ANY : v1::CHIRALITY_SAME);
    v1::MatchResponse rpc;
    ASSERT_TRUE(stub->Match(test::context().get(), request, &rpc).ok());
    const auto [status, body] = get_json(std::string("/api/match?source=humanoid-0&target=humanoid-1&chirality=") + chirality);
    ASSERT_EQ(status, 200) << body.dump();
    ASSERT_EQ(body["extreme"].size(), static_cast<std::size_t>(rpc.extreme_size()));
    for (int i = 0; i < rpc.extreme_size(); ++i) {
      EXPECT_EQ(body["extreme"][i][0], rpc.extreme(i).source());
      EXPECT_EQ(body["extreme"][i][1], rpc.extreme(i).target());
    }
    ASSERT_EQ(body["sparse"].size(), static_cast<std::size_t>(rpc.sparse_size()));
    ASSERT_EQ(body["dense"].size(), static_cast<std::size_t>(rpc.dense_size()));
    int differing = 0;
    for (int i = 0; i < rpc.dense_size(); ++i) differing += body["dense"][i] != rpc.dense(i);
    EXPECT_EQ(differing, 0);
    EXPECT_DOUBLE_EQ(body["cost"].get<double>(), rpc.cost());
    EXPECT_EQ(body["mirrored"], rpc.mirrored());
    EXPECT_EQ(body["chirality"], chirality);
    // The decision: the margin when the service gives one, "undecided" otherwise.
    if (rpc.has_chirality_margin()) {
      EXPECT_DOUBLE_EQ(body["chirality_margin"].get<double>(), rpc.chirality_margin());
      EXPECT_EQ(body["decision"], rpc.mirrored() ? "mirrored" : "same");
    } else {
      EXPECT_TRUE(body["chirality_margin"].is_null());
      EXPECT_EQ(body["decision"], "undecided");
    }
    EXPECT_EQ(body["chirality_frame"].is_null(), !rpc.has_chirality_frame());
    if (rpc.has_chirality_frame()) {
      EXPECT_DOUBLE_EQ(body["chirality_frame"].get<double>(), rpc.chirality_frame());
    }
  }
  const auto [status, sparse_only] = get_json("/api/match?source=humanoid-0&target=mirror-0&dense=0");
  ASSERT_EQ(status, 200);
  EXPECT_FALSE(sparse_only.contains("dense"));
  EXPECT_GE(sparse_only["extreme"].size(), 4u);
}

// Measured, not asserted: the API's match beside the Match RPC (both dense, the same pair),
// medians of 7 after one warm-up each.
TEST_F(ViewerApi, MatchLatencyBesideTheRpc) {
  auto stub = test::stub_for(server_->grpc_address);
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::vector<double> rpc_ms, http_ms;
  httplib::Client c = client();
  for (int i = 0; i < 8; ++i) {
    v1::MatchRequest request;
    request.mutable_source()->set_id("humanoid-0");
    request.mutable_target()->set_id("humanoid-1");
    request.set_dense(true);
    v1::MatchResponse rpc;
    auto t0 = std::chrono::steady_clock::now();
    ASSERT_TRUE(stub->Match(test::context().get(), request, &rpc).ok());
    auto t1 = std::chrono::steady_clock::now();
    auto r = c.Get("/api/match?source=humanoid-0&target=humanoid-1");
    auto t2 = std::chrono::steady_clock::now();
    ASSERT_TRUE(r && r->status == 200);
    if (i == 0) continue;
    rpc_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    http_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  std::printf("match humanoid-0 -> humanoid-1 (dense): Match RPC median %.2f ms, GET /api/match median %.2f ms, ratio %.2f\n",
              median(rpc_ms), median(http_ms), median(http_ms) / median(rpc_ms));
}

TEST_F(ViewerApi, RetrieveIsTheRetrieveRpcsAnswer) {
  auto stub = test::stub_for(server_->grpc_address);
  for (const auto& [name, proto] : std::vector<std::pair<std::string, v1::Chirality>>{
           {"same", v1::CHIRALITY_SAME}, {"mirror", v1::CHIRALITY_MIRROR}, {"any", v1::CHIRALITY_ANY}}) {
    v1::RetrieveRequest request;
    request.mutable_query()->set_id("humanoid-0");
    request.set_k(3);
    request.set_chirality(proto);
    v1::RetrieveResponse rpc;
    ASSERT_TRUE(stub->Retrieve(test::context().get(), request, &rpc).ok());
    const auto [status, body] = get_json("/api/retrieve?query=humanoid-0&k=3&chirality=" + name);
    ASSERT_EQ(status, 200) << body.dump();
    ASSERT_EQ(body["hits"].size(), static_cast<std::size_t>(rpc.hits_size())) << name;
    EXPECT_EQ(rpc.hits_size(), 3);
    for (int i = 0; i < rpc.hits_size(); ++i) {
      const json& h = body["hits"][i];
      EXPECT_EQ(h["id"], rpc.hits(i).id()) << name << " hit " << i;
      if (std::isfinite(rpc.hits(i).score())) {
        EXPECT_DOUBLE_EQ(h["score"].get<double>(), rpc.hits(i).score());
      } else {
        EXPECT_TRUE(h["score"].is_null());
      }
      EXPECT_EQ(h["mirrored"], rpc.hits(i).mirrored());
      EXPECT_EQ(h["decision"] == "undecided", !rpc.hits(i).has_chirality_margin());
      EXPECT_EQ(h["chirality_margin"].is_null(), !rpc.hits(i).has_chirality_margin());
      EXPECT_EQ(h["chirality_frame"].is_null(), !rpc.hits(i).has_chirality_frame());
    }
  }
  // k defaults to 10, capped by the store: the other three.
  const auto [status, body] = get_json("/api/retrieve?query=sphere-0");
  ASSERT_EQ(status, 200);
  EXPECT_EQ(body["hits"].size(), 3u);
}

TEST_F(ViewerApi, SrdOfAnExtremeTupleIsAHistogram) {
  const auto [status, shape] = get_json("/api/shapes/humanoid-0");
  const int k = shape["tuple_srd_bins"];
  ASSERT_GT(k, 1);
  const auto [s, cyclic] = get_json("/api/shapes/humanoid-0/srd?tuple=1");
  ASSERT_EQ(s, 200) << cyclic.dump();
  EXPECT_EQ(cyclic["bins"], k);
  ASSERT_EQ(cyclic["srd"].size(), static_cast<std::size_t>(k));
  double sum = 0;
  for (const auto& row : cyclic["srd"]) {
    ASSERT_EQ(row.size(), static_cast<std::size_t>(k));
    for (double v : row) {
      EXPECT_GE(v, 0.0);
      sum += v;
    }
  }
  EXPECT_NEAR(sum, 1.0, 1e-4);  // a joint histogram normalised to sum 1 (core/srd.hpp)
  // The same tuple by its positions; and reversed pairs give another histogram.
  const std::vector<int> t = cyclic["tuple"];
  const std::string explicit_tuple = std::to_string(t[0]) + "," + std::to_string(t[1]) + "," + std::to_string(t[2]) + "," +
                                     std::to_string(t[3]);
  const auto [s2, same] = get_json("/api/shapes/humanoid-0/srd?tuple=" + explicit_tuple);
  ASSERT_EQ(s2, 200);
  EXPECT_EQ(same["srd"], cyclic["srd"]);
  EXPECT_EQ(same["input_vertices"][0], shape["extreme"][t[0]]["input_vertex"]);
  const auto [s3, swapped] = get_json("/api/shapes/humanoid-0/srd?tuple=" + std::to_string(t[2]) + "," +
                                      std::to_string(t[3]) + "," + std::to_string(t[0]) + "," + std::to_string(t[1]));
  ASSERT_EQ(s3, 200);
  EXPECT_NE(swapped["srd"], cyclic["srd"]);
}

TEST_F(ViewerApi, BadParametersAre400sWithAReason) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"/api/match?source=humanoid-0", "missing parameter 'target'"},
      {"/api/match?source=humanoid-0&target=humanoid-1&chirality=left", "chirality"},
      {"/api/match?source=humanoid-0&target=humanoid-1&dense=2", "dense"},
      {"/api/match?source=humanoid-0&target=humanoid-1&method=best", "best"},
      {"/api/match?source=humanoid-0&target=humanoid-1&colour=red", "unknown parameter 'colour'"},
      {"/api/match?source=humanoid-0&source=humanoid-1&target=x", "given twice"},
      {"/api/retrieve?query=humanoid-0&k=0", "'k'"},
      {"/api/retrieve?query=humanoid-0&k=3x", "'k'"},
      {"/api/retrieve?query=humanoid-0&k=101", "'k'"},
      {"/api/retrieve?k=3", "missing parameter 'query'"},
      {"/api/shapes/humanoid-0/srd", "missing parameter 'tuple'"},
      {"/api/shapes/humanoid-0/srd?tuple=0,1,1,2", "repeats"},
      {"/api/shapes/humanoid-0/srd?tuple=0,1,2", "four extreme positions"},
      {"/api/shapes/humanoid-0/srd?tuple=99", "'tuple'"},
      {"/api/shapes/humanoid-0/mesh?format=obj", "format"},
      {"/api/shapes?page=2", "unknown parameter 'page'"},
  };
  for (const auto& [path, reason] : cases) {
    const auto [status, body] = get_json(path);
    EXPECT_EQ(status, 400) << path << ": " << body.dump();
    EXPECT_NE(body["error"].get<std::string>().find(reason), std::string::npos) << path << ": " << body.dump();
  }
}

TEST_F(ViewerApi, UnknownIdsAndPathsAre404s) {
  for (const std::string path : {"/api/shapes/nobody", "/api/shapes/nobody/mesh", "/api/shapes/nobody/srd?tuple=0",
                                 "/api/match?source=humanoid-0&target=nobody", "/api/retrieve?query=nobody",
                                 "/api/nothing"}) {
    const auto [status, body] = get_json(path);
    EXPECT_EQ(status, 404) << path << ": " << body.dump();
    EXPECT_FALSE(body["error"].get<std::string>().empty()) << path;
  }
  const auto [status, body] = get_json("/api/match?source=humanoid-0&target=nobody");
  EXPECT_NE(body["error"].get<std::string>().find("nobody"), std::string::npos) << body.dump();
}

// With TLS and tokens the viewer is HTTPS with the same certificate and every /api/ request needs
// the bearer token; the page itself opens without one.
TEST(ViewerSecurity, TokensApplyOverHttps) {
  test::TempDir dir;
  const test::TestCertificates certs = test::make_certificates(dir.path());
  const std::string token = "srd-viewer-test-token-0123456789";
  const std::string tokens = test::write_file(dir.sub("tokens"), token + "\n");
  test::ViewerServer s = test::start_viewer_server({"--db", dir.sub("db"), "--listen", "127.0.0.1:0", "--http",
                                                    "127.0.0.1:0", "--quiet", "--tls-cert", certs.server_cert,
                                                    "--tls-key", certs.server_key, "--auth-token-file", tokens});
  httplib::SSLClient c("127.0.0.1", s.http_port);
  c.set_ca_cert_path(certs.server_cert.c_str());
  c.enable_server_certificate_verification(true);
  auto page = c.Get("/");
  ASSERT_TRUE(page) << httplib::to_string(page.error());
  EXPECT_EQ(page->status, 200);
  auto none = c.Get("/api/shapes");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_EQ(none->get_header_value("WWW-Authenticate"), "Bearer");
  EXPECT_NE(none->body.find("missing bearer token"), std::string::npos);
  auto wrong = c.Get("/api/shapes", {{"Authorization", "Bearer " + token + "x"}});
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  auto right = c.Get("/api/shapes", {{"Authorization", "Bearer " + token}});
  ASSERT_TRUE(right);
  EXPECT_EQ(right->status, 200);
  EXPECT_EQ(json::parse(right->body)["total"], 0);
  // Plain HTTP on the HTTPS port gets no answer.
  httplib::Client plain("127.0.0.1", s.http_port);
  plain.set_read_timeout(5, 0);
  auto r = plain.Get("/");
  EXPECT_TRUE(!r || r->status != 200);
  EXPECT_EQ(test::stop_viewer_server(s), 0);
}

TEST(ViewerSecurity, PlaintextBeyondLoopbackIsRefusedAndOffByDefault) {
  test::TempDir dir;
  const std::string binary = std::string(SRD_BINARY_DIR) + "/server/srd-server --db " + dir.sub("db") +
                             " --listen 127.0.0.1:0 --quiet";
  const test::CliRun refused = test::run_command(binary + " --http 0.0.0.0:0");
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.err.find("refusing to serve HTTP on 0.0.0.0:0 without TLS"), std::string::npos) << refused.err;
  const test::CliRun bad = test::run_command(binary + " --http 127.0.0.1");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("host:port"), std::string::npos) << bad.err;
  // Without --http: the "listening" line alone (stopped by SIGTERM after 3 s: timeout's 124).
  const test::CliRun plain = test::run_command("timeout -s TERM 3 " + std::string(SRD_BINARY_DIR) +
                                               "/server/srd-server --db " + dir.sub("db2") + " --listen 127.0.0.1:0 --quiet");
  EXPECT_EQ(plain.exit_code, 124) << plain.err;
  EXPECT_EQ(plain.out.rfind("listening 127.0.0.1:", 0), 0u) << plain.out;
  EXPECT_EQ(plain.out.find("http"), std::string::npos) << plain.out;
}

}  // namespace
}  // namespace srd
