#include "server/http_api.hpp"

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <array>
#include <cstring>
#include <limits>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/assignment_cost.hpp"
#include "core/error.hpp"
#include "core/matcher.hpp"
#include "core/srd.hpp"
#include "server/auth.hpp"
#include "server/convert.hpp"
#include "server/http_viewer_assets.hpp"
#include "server/server.hpp"
#include "server/shape_service.hpp"
#include "server/shape_store.hpp"

// Last: <resolv.h>, which it includes, defines the macro _res, a name Eigen's templates use.
#include <httplib.h>

namespace srd::server {
namespace {

using json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

// With a charset: cpp-httplib compresses bare "application/json" and every "text/..." body by
// brotli at its highest quality, per request, when the client accepts it — 5 to 10 s for
// three.js here (measured), tens of ms for a dense map; these types are sent as they are.
constexpr const char* kJson = "application/json; charset=utf-8";

constexpr int kHttpThreads = 24;  // HTTP connections served at once

// An error answer: the status and {"error": reason}.
struct HttpError {
  int status;
  std::string reason;
};

int http_status(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kInvalidArgument: return 400;
    case ErrorKind::kNotFound: return 404;
    case ErrorKind::kFailedPrecondition: return 409;
    case ErrorKind::kResourceExhausted: return 429;
    default: return 500;
  }
}

// A finite number, or null (the proto's +inf "cannot decide" and absent optionals).
json finite_or_null(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

// The handedness decision of a match or hit: which comparison won and by how much; "undecided"
// when the service gives no margin (SRD undecided, or a chirality that decides nothing). Beside
// it the protrusion frame's agreement where the frame decided (chirality_frame), else null.
template <class Message>
json decision_json(const Message& m) {
  const json frame = m.has_chirality_frame() ? json(m.chirality_frame()) : json(nullptr);
  if (!m.has_chirality_margin() || !std::isfinite(m.chirality_margin()))
    return {{"decision", "undecided"}, {"chirality_margin", nullptr}, {"chirality_frame", frame}};
  return {{"decision", m.mirrored() ? "mirrored" : "same"}, {"chirality_margin", m.chirality_margin()},
          {"chirality_frame", frame}};
}

json summary_json(const v1::ShapeSummary& s) {
  return {{"id", s.id()},
          {"source_name", s.source_name()},
          {"num_input_vertices", s.num_input_vertices()},
          {"num_vertices", s.num_vertices()},
          {"num_faces", s.num_faces()},
          {"num_sparse", s.num_sparse()},
          {"num_extreme", s.num_extreme()},
          {"has_dense_data", s.has_dense_data()},
          {"ingested_unix_ms", s.ingested_unix_ms()},
          {"features_ms", s.features_ms()},
          {"parameters_match", s.parameters_match()}};
}

// The query parameters of `request`, each name at most once and among `allowed`.
void check_params(const httplib::Request& request, std::initializer_list<const char*> allowed) {
  for (auto it = request.params.begin(); it != request.params.end(); ++it) {
    bool known = false;
    for (const char* a : allowed) known = known || it->first == a;
    if (!known) throw HttpError{400, "unknown parameter '" + it->first + "'"};
    if (request.params.count(it->first) > 1) throw HttpError{400, "parameter '" + it->first + "' given twice"};
  }
}

std::string required_param(const httplib::Request& request, const char* name) {
  if (!request.has_param(name) || request.get_param_value(name).empty())
    throw HttpError{400, std::string("missing parameter '") + name + "'"};
  return request.get_param_value(name);
}

// A decimal integer in [lo, hi], all of the text.
int int_param(const std::string& text, const char* name, int lo, int hi) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || v < lo || v > hi)
    throw HttpError{400, std::string("parameter '") + name + "' must be an integer in [" + std::to_string(lo) + ", " +
                             std::to_string(hi) + "], not '" + text + "'"};
  return static_cast<int>(v);
}

Chirality chirality_param(const httplib::Request& request) {
  if (!request.has_param("chirality")) return Chirality::kSame;
  const std::string name = request.get_param_value("chirality");
  if (name == "same") return Chirality::kSame;
  if (name == "mirror") return Chirality::kMirror;
  if (name == "any") return Chirality::kAny;
  throw HttpError{400, "parameter 'chirality' must be same, mirror or any, not '" + name + "'"};
}

// The `tuple` parameter among m extreme points: a cyclic tuple's index i, (e_i, e_i+1, e_i+2,
// e_i+3), or four distinct positions a,b,c,d.
std::array<int, 4> tuple_param(const std::string& text, int m) {
  if (text.find(',') == std::string::npos) return cyclic_tuples(m).at(int_param(text, "tuple", 0, m - 1));
  std::array<int, 4> tuple{};
  std::size_t start = 0;
  for (int j = 0; j < 4; ++j) {
    const std::size_t end = text.find(',', start);
    if ((j < 3) != (end != std::string::npos))
      throw HttpError{400, "parameter 'tuple' must be a cyclic index or four extreme positions a,b,c,d"};
    tuple[j] = int_param(text.substr(start, end - start), "tuple", 0, m - 1);
    start = end + 1;
  }
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b)
      if (tuple[a] == tuple[b]) throw HttpError{400, "parameter 'tuple' repeats an extreme position"};
  return tuple;
}

const char* chirality_name(Chirality c) {
  return c == Chirality::kSame ? "same" : c == Chirality::kMirror ? "mirror" : "any";
}

}  // namespace

struct HttpApi::Impl {
  Impl(const ShapeService& s, const ShapeStore& st, const ServerOptions& options) : service(s), store(st) {
    const std::string& listen = options.http_listen;
    const std::size_t colon = listen.rfind(':');
    if (colon == std::string::npos || colon == 0) throw invalid_argument("--http needs host:port, not '" + listen + "'");
    host = listen.substr(0, colon);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    int wanted_port = 0;
    try {
      wanted_port = int_param(listen.substr(colon + 1), "--http port", 0, 65535);
    } catch (const HttpError& e) {
      throw invalid_argument(e.reason);
    }
    const bool tls = !options.tls_cert_file.empty();
    if (!tls && !options.insecure && !is_loopback_listen(listen))
      throw Error(ErrorKind::kFailedPrecondition,
                  "refusing to serve HTTP on " + listen +
                      " without TLS: give --tls-cert and --tls-key, or --insecure to serve plaintext beyond this machine");
    if (!options.auth_token_file.empty()) tokens = std::make_unique<BearerTokenProcessor>(read_token_file(options.auth_token_file));
    if (tls) {
      http = std::make_unique<httplib::SSLServer>(
          options.tls_cert_file.c_str(), options.tls_key_file.c_str(),
          options.tls_client_ca_file.empty() ? nullptr : options.tls_client_ca_file.c_str());
      is_tls = true;
    } else {
      http = std::make_unique<httplib::Server>();
    }
    if (!http->is_valid()) throw Error(ErrorKind::kFailedPrecondition, "cannot set up the HTTP server's TLS on " + listen);
    // A browser keeps up to six connections alive per server and each holds a pool thread while
    // it idles: 8 threads and a 5 s keep-alive stalled the page's loads by seconds (measured).
    http->new_task_queue = [] { return new httplib::ThreadPool(kHttpThreads); };
    http->set_keep_alive_timeout(1);
    routes();
    if (options.log_requests)
      http->set_logger([](const httplib::Request& req, const httplib::Response& res) {
        std::fprintf(stderr, "srd-server: HTTP %s %s status=%d bytes=%zu\n", req.method.c_str(), req.path.c_str(),
                     res.status, res.body.size());
      });
    port = wanted_port == 0 ? http->bind_to_any_port(host) : (http->bind_to_port(host, wanted_port) ? wanted_port : -1);
    if (port <= 0) throw Error(ErrorKind::kFailedPrecondition, "cannot listen for HTTP on " + listen);
    thread = std::thread([this] { http->listen_after_bind(); });
  }

  ~Impl() {
    http->stop();
    if (thread.joinable()) thread.join();
  }

  // Runs an API handler: the token first, then `work` filling a JSON body (or a binary one);
  // srd::Error and HttpError become their status with {"error": reason}.
  template <class Work>
  httplib::Server::Handler api(Work work) {
    return [this, work](const httplib::Request& request, httplib::Response& response) {
      int status = 200;
      std::string reason;
      try {
        authorize(request);
        work(request, response);
        return;
      } catch (const HttpError& e) {
        status = e.status;
        reason = e.reason;
      } catch (const Error& e) {
        status = http_status(e.kind());
        reason = e.what();
      } catch (const std::bad_alloc&) {
        status = 503;
        reason = "out of memory";
      } catch (const std::exception& e) {
        status = 500;
        reason = std::string("internal error: ") + e.what();
      }
      response.status = status;
      if (status == 401) response.set_header("WWW-Authenticate", "Bearer");
      response.set_content(json{{"error", reason}}.dump(), kJson);
    };
  }

  void authorize(const httplib::Request& request) const {
    if (!tokens) return;
    const std::string header = request.get_header_value("Authorization");
    const std::string prefix = "Bearer ";
    if (header.rfind(prefix, 0) != 0) throw HttpError{401, "missing bearer token (Authorization: Bearer TOKEN)"};
    if (!tokens->accepts(header.substr(prefix.size()))) throw HttpError{401, "invalid bearer token"};
  }

  static void send_json(httplib::Response& response, const json& body) {
    response.set_header("Cache-Control", "no-store");
    response.set_content(body.dump(), kJson);
  }

  // The stored shape with its features (404 when absent).
  v1::ShapeRecord record(const std::string& id) const {
    v1::GetRequest request;
    request.set_id(id);
    request.set_include_features(true);
    v1::GetResponse response;
    service.get(request, response);
    return response.record();
  }

  // One handler per endpoint (below), each behind the token check and the error mapping of api().
  void routes() {
    http->Get("/api/shapes", api([this](const httplib::Request& q, httplib::Response& r) { list_shapes(q, r); }));
    http->Get(R"(/api/shapes/([^/]+))", api([this](const httplib::Request& q, httplib::Response& r) { get_shape(q, r); }));
    http->Get(R"(/api/shapes/([^/]+)/mesh)", api([this](const httplib::Request& q, httplib::Response& r) { get_mesh(q, r); }));
    http->Get(R"(/api/shapes/([^/]+)/srd)", api([this](const httplib::Request& q, httplib::Response& r) { get_srd(q, r); }));
    http->Get("/api/match", api([this](const httplib::Request& q, httplib::Response& r) { match(q, r); }));
    http->Get("/api/retrieve", api([this](const httplib::Request& q, httplib::Response& r) { retrieve(q, r); }));

    http->Get(R"(/api/.*)", api([](const httplib::Request& req, httplib::Response&) {
      throw HttpError{404, "no endpoint " + req.path};
    }));

    http->Get(R"(/.*)", page);
  }

  // GET /api/shapes: every stored shape's summary.
  void list_shapes(const httplib::Request& req, httplib::Response& res) const {
    check_params(req, {});
    json shapes = json::array();
    v1::ListRequest request;
    request.set_page_size(1000);
    int64_t total = 0;
    do {
      v1::ListResponse page;
      service.list(request, page);
      for (const auto& s : page.shapes()) shapes.push_back(summary_json(s));
      total = page.total();
      request.set_page_token(page.next_page_token());
    } while (!request.page_token().empty());
    send_json(res, {{"total", total}, {"shapes", shapes}});
  }

  // GET /api/shapes/{id}: its summary, extreme points, spectrum and warnings.
  void get_shape(const httplib::Request& req, httplib::Response& res) const {
    check_params(req, {});
    const v1::ShapeRecord r = record(req.matches[1]);
    const v1::ShapeFeatures& f = r.features();
    const std::vector<int> input_vertex = input_vertices(f);
    json extreme = json::array();
    for (int i = 0; i < f.extreme_size(); ++i) {
      const int sparse = f.extreme(i);
      const int prepared = f.sparse(sparse);
      extreme.push_back({{"index", i},
                         {"prepared_vertex", prepared},
                         {"input_vertex", input_vertex.at(static_cast<size_t>(prepared))},
                         {"hks", f.sparse_hks(sparse)}});
    }
    send_json(res, {{"summary", summary_json(r.summary())},
                    {"extreme", extreme},
                    {"tuple_srd_points", f.tuple_srd_points()},
                    {"tuple_srd_bins", f.tuple_srd_bins()},
                    {"eigenvalues", std::vector<double>(f.eigenvalues().begin(), f.eigenvalues().end())},
                    {"hks_time", f.hks_time()},
                    {"warnings", std::vector<std::string>(f.warnings().begin(), f.warnings().end())}});
  }

  // GET /api/shapes/{id}/mesh: the normalised mesh, binary or JSON.
  void get_mesh(const httplib::Request& req, httplib::Response& res) const {
    check_params(req, {"format"});
    const std::string format = req.has_param("format") ? req.get_param_value("format") : "binary";
    if (format != "binary" && format != "json")
      throw HttpError{400, "parameter 'format' must be binary or json, not '" + format + "'"};
    const std::string id = req.matches[1];
    const v1::ShapeRecord r = record(id);
    const std::optional<v1::DenseData> dense = store.get_dense(id);
    if (!dense || !dense->has_mesh()) throw HttpError{404, "no mesh stored for '" + id + "'"};
    mesh_answer(r.features(), dense->mesh(), format == "json", res);
  }

  // GET /api/shapes/{id}/srd?tuple=: the SRD of one extreme tuple, k×k.
  void get_srd(const httplib::Request& req, httplib::Response& res) const {
    check_params(req, {"tuple"});
    const v1::ShapeRecord r = record(req.matches[1]);
    const v1::ShapeFeatures& f = r.features();
    const int m = f.tuple_srd_points();
    if (m < 4) throw HttpError{409, "'" + r.summary().id() + "' has fewer than 4 extreme points: no tuple SRDs"};
    const std::array<int, 4> tuple = tuple_param(required_param(req, "tuple"), m);
    const TupleDescriptors srds(m, f.tuple_srd_bins(),
                                std::vector<float>(f.tuple_srd_histograms().begin(), f.tuple_srd_histograms().end()));
    const Eigen::MatrixXd d = srds.descriptor(tuple[0], tuple[1], tuple[2], tuple[3]);
    json rows = json::array();
    for (int i = 0; i < d.rows(); ++i) {
      json row = json::array();
      for (int j = 0; j < d.cols(); ++j) row.push_back(d(i, j));
      rows.push_back(row);
    }
    json vertices = json::array();
    const std::vector<int> input_vertex = input_vertices(f);
    for (int p : tuple) vertices.push_back(input_vertex.at(static_cast<size_t>(f.sparse(f.extreme(p)))));
    send_json(res, {{"id", r.summary().id()},
                    {"tuple", tuple},
                    {"input_vertices", vertices},
                    {"bins", d.rows()},
                    {"srd", rows}});
  }

  // GET /api/match: the Match RPC's answer.
  void match(const httplib::Request& req, httplib::Response& res) const {
    check_params(req, {"source", "target", "chirality", "dense", "method"});
    const auto start = Clock::now();
    MatchOptions options;
    options.chirality = chirality_param(req);
    options.dense = !req.has_param("dense") || int_param(req.get_param_value("dense"), "dense", 0, 1) == 1;
    if (req.has_param("method")) options.method = parse_match_method(req.get_param_value("method"));
    v1::MatchRequest request;
    set_match_options(options, request);
    request.mutable_source()->set_id(required_param(req, "source"));
    request.mutable_target()->set_id(required_param(req, "target"));
    v1::MatchResponse m;
    service.match(request, m);
    auto pairs = [](const auto& list) {
      json out = json::array();
      for (const auto& c : list) out.push_back({c.source(), c.target()});
      return out;
    };
    json body = {{"source", request.source().id()}, {"target", request.target().id()},
                 {"chirality", chirality_name(options.chirality)}, {"method", match_method_name(options.method)},
                 {"extreme", pairs(m.extreme())}, {"sparse", pairs(m.sparse())}};
    if (options.dense) body["dense"] = std::vector<int>(m.dense().begin(), m.dense().end());
    body["cost"] = finite_or_null(m.cost());
    body["distortion"] = finite_or_null(m.distortion());
    body["srd_decided"] = m.srd_decided();
    body["mirrored"] = m.mirrored();
    body.update(decision_json(m));
    body["limb_frame"] = m.has_limb_frame() ? json(m.limb_frame()) : json(nullptr);
    body["limb_frame_replaced"] = m.limb_frame_replaced();
    body["zoomout_start"] = m.zoomout_start();
    body["warnings"] = std::vector<std::string>(m.warnings().begin(), m.warnings().end());
    body["match_ms"] = m.match_ms();
    body["api_ms"] = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    send_json(res, body);
  }

  // GET /api/retrieve: the Retrieve RPC's hits with their handedness decisions.
  void retrieve(const httplib::Request& req, httplib::Response& res) const {
    check_params(req, {"query", "k", "chirality"});
    v1::RetrieveRequest request;
    request.mutable_query()->set_id(required_param(req, "query"));
    request.set_k(req.has_param("k") ? int_param(req.get_param_value("k"), "k", 1, service.options().max_k) : 10);
    const Chirality chirality = chirality_param(req);
    request.set_chirality(to_proto(chirality));
    v1::RetrieveResponse r;
    service.retrieve(request, r);
    json hits = json::array();
    for (const auto& h : r.hits()) {
      json hit = {{"id", h.id()},
                  {"score", finite_or_null(h.score())},
                  {"srd_cost", finite_or_null(h.srd_cost())},
                  {"distortion", finite_or_null(h.distortion())},
                  {"prefilter_distance", h.prefilter_distance()},
                  {"mirrored", h.mirrored()}};
      hit.update(decision_json(h));
      hits.push_back(hit);
    }
    send_json(res, {{"query", request.query().id()}, {"k", request.k()}, {"chirality", chirality_name(chirality)},
                    {"hits", hits}, {"considered", r.considered()}, {"reranked", r.reranked()},
                    {"incompatible", r.incompatible()}});
  }

  // The page: "/" is index.html (query strings carry the deep links); everything else by path.
  static void page(const httplib::Request& req, httplib::Response& res) {
    const std::string path = req.path == "/" ? "/index.html" : req.path;
    for (const ViewerAsset& a : viewer_assets()) {
      if (a.path != path) continue;
      res.set_content(std::string(a.bytes), std::string(a.content_type));
      return;
    }
    res.status = 404;
    res.set_content(viewer_assets().empty() && path == "/index.html"
                        ? "this srd-server was built without the viewer (-DSRD_VIEWER=OFF); the API is under /api/\n"
                        : "not found: " + req.path + "\n",
                    "text/plain");
  }

  // The prepared mesh (normalised: the features' centroid and scale applied, oriented) with its
  // prepared → input vertex map, binary or JSON.
  static void mesh_answer(const v1::ShapeFeatures& f, const v1::TriangleMesh& mesh, bool as_json, httplib::Response& res) {
    const bool doubles = mesh.vertices_size() > 0;
    const int nv = (doubles ? mesh.vertices_size() : mesh.vertices_float_size()) / 3;
    const int nf = mesh.faces_size() / 3;
    const std::vector<int> input_vertex = input_vertices(f);
    if (nv != static_cast<int>(input_vertex.size()))
      throw Error(ErrorKind::kInternal, "the stored mesh has " + std::to_string(nv) + " vertices, its features " +
                                            std::to_string(input_vertex.size()));
    auto coordinate = [&](int i) { return doubles ? static_cast<float>(mesh.vertices(i)) : mesh.vertices_float(i); };
    if (as_json) {
      std::vector<float> positions(3 * nv);
      for (int i = 0; i < 3 * nv; ++i) positions[i] = coordinate(i);
      send_json(res, {{"num_vertices", nv}, {"num_faces", nf}, {"positions", positions},
                      {"faces", std::vector<int>(mesh.faces().begin(), mesh.faces().end())},
                      {"input_vertex", input_vertex}});
      return;
    }
    static_assert(std::numeric_limits<float>::is_iec559);
    std::string body(16 + 12 * static_cast<std::size_t>(nv) + 12 * static_cast<std::size_t>(nf) + 4 * static_cast<std::size_t>(nv), '\0');
    char* out = body.data();
    auto put = [&out](const void* p, std::size_t n) {
      std::memcpy(out, p, n);
      out += n;
    };
    const uint32_t header[4] = {0x4d445253u /* "SRDM" */, 1u, static_cast<uint32_t>(nv), static_cast<uint32_t>(nf)};
    put(header, sizeof header);
    for (int i = 0; i < 3 * nv; ++i) {
      const float x = coordinate(i);
      put(&x, 4);
    }
    put(mesh.faces().data(), 12 * static_cast<std::size_t>(nf));
    put(input_vertex.data(), 4 * static_cast<std::size_t>(nv));
    res.set_header("Cache-Control", "no-store");
    res.set_content(std::move(body), "application/octet-stream");
  }

  const ShapeService& service;
  const ShapeStore& store;
  std::unique_ptr<BearerTokenProcessor> tokens;
  std::unique_ptr<httplib::Server> http;
  std::string host;
  int port = 0;
  bool is_tls = false;
  std::thread thread;
};

HttpApi::HttpApi(const ShapeService& service, const ShapeStore& store, const ServerOptions& options)
    : impl_(std::make_unique<Impl>(service, store, options)) {}

HttpApi::~HttpApi() = default;

std::string HttpApi::address() const {
  const std::string& h = impl_->host;
  return (h.find(':') != std::string::npos ? "[" + h + "]" : h) + ":" + std::to_string(impl_->port);
}

bool HttpApi::tls() const { return impl_->is_tls; }

}  // namespace srd::server
