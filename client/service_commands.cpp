// srd ingest / match --server / retrieve / list / get / delete / stats / health: the gRPC client
// of srd-server (issue 5). JSON with --json, readable tables otherwise.

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "client/channel.hpp"
#include "client/commands.hpp"
#include "core/enum_names.hpp"
#include "core/error.hpp"
#include "core/mesh_io.hpp"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/convert.hpp"
#include "srd/v1/srd.grpc.pb.h"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

struct Connection {
  std::string server = "127.0.0.1:50051";
  ChannelOptions security;  // TLS and token (client/channel.hpp)
  int timeout_s = 600;
  bool json_out = false;
};

void add_connection_options(CLI::App* cmd, Connection& c) {
  cmd->add_option("--server", c.server, "srd-server address host:port")->capture_default_str();
  cmd->add_option("--timeout", c.timeout_s, "deadline per call, seconds")->capture_default_str();
  cmd->add_flag("--json", c.json_out, "JSON output instead of a table");
  add_channel_options(cmd, c.security);
}

std::shared_ptr<grpc::Channel> channel(const Connection& c) { return make_channel(c.server, c.security); }

std::unique_ptr<grpc::ClientContext> context(const Connection& c) {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(c.timeout_s));
  return ctx;
}

// The client's one mapping from a gRPC status to core's error kinds (and so to exit codes).
ErrorKind error_kind(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE: return ErrorKind::kInvalidArgument;
    case grpc::StatusCode::NOT_FOUND: return ErrorKind::kNotFound;
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ALREADY_EXISTS: return ErrorKind::kFailedPrecondition;
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return ErrorKind::kResourceExhausted;
    case grpc::StatusCode::UNAUTHENTICATED:     // a missing or wrong token: the caller's input
    case grpc::StatusCode::PERMISSION_DENIED: return ErrorKind::kFailedPrecondition;
    case grpc::StatusCode::DATA_LOSS: return ErrorKind::kDataLoss;
    default: return ErrorKind::kInternal;  // UNAVAILABLE, DEADLINE_EXCEEDED, INTERNAL, ...
  }
}

const char* code_name(int code) {
  static const char* names[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
                                "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
                                "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL",
                                "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
  return code >= 0 && code <= 16 ? names[code] : "UNKNOWN";
}

void check(const grpc::Status& status, const Connection& c, const std::string& what) {
  if (status.ok()) return;
  throw Error(error_kind(status.error_code()),
              what + " (" + c.server + "): " + code_name(status.error_code()) + ": " + status.error_message());
}

bool is_mesh_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return std::tolower(ch); });
  return ext == ".off" || ext == ".obj" || ext == ".ply";
}

v1::Mesh mesh_file_message(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kNotFound, "cannot open " + path);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  v1::Mesh mesh;
  mesh.mutable_file()->set_data(bytes.str());
  mesh.mutable_file()->set_format(server::to_proto(mesh_format_from_path(path)));
  mesh.mutable_file()->set_name(fs::path(path).filename().string());
  return mesh;
}

std::string fixed(double x, int digits) {
  if (std::isinf(x)) return "inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  return buf;
}

// --- ingest ---------------------------------------------------------------------------------

struct IngestArgs {
  Connection c;
  std::vector<std::string> paths;
  std::string id;
  bool replace = false;
};

void run_ingest(const IngestArgs& args) {
  // Files and folders (recursive), in a stable order; ids from file names unless --id.
  std::vector<std::pair<std::string, std::string>> items;  // (id, path)
  for (const auto& p : args.paths) {
    if (fs::is_directory(p)) {
      std::vector<std::string> found;
      for (const auto& e : fs::recursive_directory_iterator(p))
        if (e.is_regular_file() && is_mesh_file(e.path())) found.push_back(e.path().string());
      std::sort(found.begin(), found.end());
      for (const auto& f : found) items.emplace_back(fs::path(f).stem().string(), f);
    } else if (fs::is_regular_file(p)) {
      items.emplace_back(fs::path(p).stem().string(), p);
    } else {
      throw Error(ErrorKind::kNotFound, "no file or folder " + p);
    }
  }
  if (!args.id.empty()) {
    if (items.size() != 1) throw invalid_argument("--id needs exactly one mesh file, got " + std::to_string(items.size()));
    items[0].first = args.id;
  }
  std::map<std::string, std::string> seen;
  for (const auto& [id, path] : items)
    if (!seen.emplace(id, path).second)
      throw invalid_argument("id '" + id + "' of " + path + " repeats " + seen[id] + " (rename one, or ingest it with --id)");
  if (items.empty()) throw invalid_argument("no .off/.obj/.ply files in the given paths");

  auto stub = v1::Srd::NewStub(channel(args.c));
  auto ctx = context(args.c);
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(args.c.timeout_s) * static_cast<int>(items.size()));
  auto stream = stub->IngestStream(ctx.get());
  std::vector<std::string> unreadable;  // files the client could not read: reported, not sent
  // The writer runs beside the reader; the server's window and gRPC flow control pace it.
  std::thread writer([&] {
    for (const auto& [id, path] : items) {
      v1::IngestRequest request;
      request.set_id(id);
      request.set_skip_existing(!args.replace);  // resumable: ids already stored are skipped
      request.set_replace(args.replace);
      try {
        *request.mutable_mesh() = mesh_file_message(path);
      } catch (const Error& e) {
        unreadable.push_back(id + ": " + e.what());
        continue;
      }
      if (!stream->Write(request)) break;
    }
    stream->WritesDone();
  });

  const bool terminal = isatty(STDERR_FILENO);
  const auto start = std::chrono::steady_clock::now();
  int stored = 0, skipped = 0;
  json failed = json::array();
  v1::IngestStreamResponse answer;
  size_t done = 0;
  while (stream->Read(&answer)) {
    ++done;
    if (answer.code() != 0) failed.push_back({{"id", answer.id()}, {"code", code_name(answer.code())}, {"reason", answer.message()}});
    else if (answer.result().skipped()) ++skipped;
    else ++stored;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double rate = done / std::max(s, 1e-9);
    const double eta = (items.size() - done) / std::max(rate, 1e-9);
    if (terminal) {
      const int width = 30, filled = static_cast<int>(width * done / items.size());
      std::fprintf(stderr, "\r[%s%s] %zu/%zu %.1f shapes/s ETA %.0fs ", std::string(filled, '#').c_str(),
                   std::string(width - filled, '.').c_str(), done, items.size(), rate, eta);
    } else {
      std::fprintf(stderr, "ingest %zu/%zu %s: %s%s%s\n", done, items.size(), answer.id().c_str(),
                   answer.code() != 0 ? code_name(answer.code()) : answer.result().skipped() ? "skipped" : "stored",
                   answer.code() != 0 ? " " : "", answer.message().c_str());
    }
  }
  writer.join();
  if (terminal) std::fprintf(stderr, "\n");
  const grpc::Status status = stream->Finish();
  for (const auto& u : unreadable) failed.push_back({{"id", u.substr(0, u.find(':'))}, {"code", "NOT_FOUND"}, {"reason", u}});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (args.c.json_out) {
    std::printf("%s\n", json{{"files", items.size()}, {"stored", stored}, {"skipped", skipped},
                             {"failed", failed}, {"seconds", seconds}}.dump(2).c_str());
  } else {
    std::printf("%zu files: %d stored, %d skipped (already stored), %zu failed, %.1f s\n", items.size(), stored,
                skipped, failed.size(), seconds);
    for (const auto& f : failed)
      std::printf("  failed %s: %s %s\n", f["id"].get<std::string>().c_str(), f["code"].get<std::string>().c_str(),
                  f["reason"].get<std::string>().c_str());
  }
  check(status, args.c, "ingest stream");
  if (done + unreadable.size() < items.size())
    throw Error(ErrorKind::kInternal, "the stream ended after " + std::to_string(done) + " of " +
                                          std::to_string(items.size()) + " answers; run again to resume");
  if (!failed.empty()) throw Error(ErrorKind::kInvalidArgument, std::to_string(failed.size()) + " shapes failed");
}

// --- retrieve / list / get / delete / stats / health -----------------------------------------

// An argument naming an existing mesh file is sent inline; anything else is a stored id.
v1::ShapeRef shape_ref(const std::string& arg) {
  v1::ShapeRef ref;
  if (is_mesh_file(arg) && fs::is_regular_file(arg)) *ref.mutable_mesh() = mesh_file_message(arg);
  else ref.set_id(arg);
  return ref;
}

struct RetrieveArgs {
  Connection c;
  std::string query;
  int k = 10;
  int rerank = 0;
  std::string chirality = chirality_name(MatchOptions{}.chirality);
  std::optional<double> distortion_weight;  // unset: the server's default
};

void run_retrieve(const RetrieveArgs& args) {
  auto stub = v1::Srd::NewStub(channel(args.c));
  v1::RetrieveRequest request;
  *request.mutable_query() = shape_ref(args.query);
  request.set_k(args.k);
  request.set_rerank(args.rerank);
  request.set_chirality(server::to_proto(parse_chirality(args.chirality)));
  if (args.distortion_weight) request.set_rerank_distortion_weight(*args.distortion_weight);
  v1::RetrieveResponse response;
  check(stub->Retrieve(context(args.c).get(), request, &response), args.c, "retrieve " + args.query);
  if (args.c.json_out) {
    json hits = json::array();
    for (const auto& h : response.hits())
      hits.push_back({{"id", h.id()}, {"score", std::isinf(h.score()) ? json(nullptr) : json(h.score())},
                      {"srd_cost", std::isinf(h.srd_cost()) ? json(nullptr) : json(h.srd_cost())},
                      {"distortion", h.distortion()}, {"prefilter_distance", h.prefilter_distance()},
                      {"mirrored", h.mirrored()},
                      {"chirality_margin", h.has_chirality_margin() ? nlohmann::ordered_json(h.chirality_margin()) : nlohmann::ordered_json()},
                      {"chirality_frame", h.has_chirality_frame() ? nlohmann::ordered_json(h.chirality_frame()) : nlohmann::ordered_json()}});
    std::printf("%s\n", json{{"query", args.query}, {"chirality", args.chirality}, {"hits", hits},
                             {"considered", response.considered()}, {"reranked", response.reranked()},
                             {"incompatible", response.incompatible()}, {"partial", response.partial()},
                             {"missing_shards", std::vector<std::string>(response.missing_shards().begin(), response.missing_shards().end())}}.dump(2).c_str());
    return;
  }
  std::printf("retrieve %s (chirality %s): %d considered, %d reranked\n", args.query.c_str(), args.chirality.c_str(),
              response.considered(), response.reranked());
  if (response.partial())  // srd-router: some shards did not answer
    std::printf("partial answer: shards missing: %s\n", [&] {
      std::string names;
      for (const auto& m : response.missing_shards()) names += (names.empty() ? "" : ", ") + m;
      return names;
    }().c_str());
  std::printf("%4s  %-28s %10s %10s %10s %10s\n", "rank", "id", "score", "srd", "distortion", "prefilter");
  for (int i = 0; i < response.hits_size(); ++i) {
    const auto& h = response.hits(i);
    std::printf("%4d  %-28s %10s %10s %10s %10s%s\n", i + 1, h.id().c_str(), fixed(h.score(), 4).c_str(),
                fixed(h.srd_cost(), 4).c_str(), fixed(h.distortion(), 4).c_str(),
                fixed(h.prefilter_distance(), 4).c_str(), h.mirrored() ? "  (mirrored)" : "");
  }
}

struct ListArgs {
  Connection c;
  int page_size = 100;
};

void run_list(const ListArgs& args) {
  auto stub = v1::Srd::NewStub(channel(args.c));
  std::vector<v1::ShapeSummary> shapes;
  std::string token;
  do {
    v1::ListRequest request;
    request.set_page_size(args.page_size);
    request.set_page_token(token);
    v1::ListResponse response;
    check(stub->List(context(args.c).get(), request, &response), args.c, "list");
    shapes.insert(shapes.end(), response.shapes().begin(), response.shapes().end());
    token = response.next_page_token();
  } while (!token.empty());
  if (args.c.json_out) {
    json out = json::array();
    for (const auto& s : shapes)
      out.push_back({{"id", s.id()}, {"source", s.source_name()}, {"vertices", s.num_input_vertices()},
                     {"sparse", s.num_sparse()}, {"extreme", s.num_extreme()}, {"dense", s.has_dense_data()},
                     {"parameters_match", s.parameters_match()}, {"features_ms", s.features_ms()}});
    std::printf("%s\n", out.dump(2).c_str());
    return;
  }
  std::printf("%-28s %9s %7s %8s %6s %6s\n", "id", "vertices", "sparse", "extreme", "dense", "params");
  for (const auto& s : shapes)
    std::printf("%-28s %9d %7d %8d %6s %6s\n", s.id().c_str(), s.num_input_vertices(), s.num_sparse(),
                s.num_extreme(), s.has_dense_data() ? "yes" : "no", s.parameters_match() ? "ok" : "OTHER");
  std::printf("%zu shapes\n", shapes.size());
}

struct IdArgs {
  Connection c;
  std::vector<std::string> ids;
  bool features = false;
};

void run_get(const IdArgs& args) {
  auto stub = v1::Srd::NewStub(channel(args.c));
  json out = json::array();
  for (const auto& id : args.ids) {
    v1::GetRequest request;
    request.set_id(id);
    request.set_include_features(args.features);
    v1::GetResponse response;
    check(stub->Get(context(args.c).get(), request, &response), args.c, "get " + id);
    const auto& s = response.record().summary();
    const auto& f = response.record().features();
    if (args.c.json_out) {
      json j = {{"id", s.id()}, {"source", s.source_name()}, {"vertices", s.num_input_vertices()},
                {"prepared_vertices", s.num_vertices()}, {"faces", s.num_faces()}, {"sparse", s.num_sparse()},
                {"extreme", s.num_extreme()}, {"dense", s.has_dense_data()}, {"parameters_match", s.parameters_match()},
                {"ingested_unix_ms", s.ingested_unix_ms()}, {"features_ms", s.features_ms()}};
      if (args.features) {
        std::vector<int> extreme;
        const std::vector<int> input_vertex = server::input_vertices(f);
        for (int e : f.extreme()) extreme.push_back(input_vertex.at(static_cast<size_t>(f.sparse(e))));
        j["extreme_input_vertices"] = extreme;
        j["eigenvalues"] = std::vector<double>(f.eigenvalues().begin(), f.eigenvalues().end());
        j["warnings"] = std::vector<std::string>(f.warnings().begin(), f.warnings().end());
      }
      out.push_back(j);
    } else {
      std::printf("%s: %d vertices (%d prepared), %d faces, %d sparse, %d extreme points, dense %s, parameters %s, "
                  "features %.0f ms%s%s\n",
                  s.id().c_str(), s.num_input_vertices(), s.num_vertices(), s.num_faces(), s.num_sparse(),
                  s.num_extreme(), s.has_dense_data() ? "yes" : "no", s.parameters_match() ? "ok" : "OTHER",
                  s.features_ms(), s.source_name().empty() ? "" : ", from ", s.source_name().c_str());
    }
  }
  if (args.c.json_out) std::printf("%s\n", (out.size() == 1 ? out[0] : out).dump(2).c_str());
}

void run_delete(const IdArgs& args) {
  auto stub = v1::Srd::NewStub(channel(args.c));
  for (const auto& id : args.ids) {
    v1::DeleteRequest request;
    request.set_id(id);
    v1::DeleteResponse response;
    check(stub->Delete(context(args.c).get(), request, &response), args.c, "delete " + id);
    if (!args.c.json_out) std::printf("deleted %s\n", id.c_str());
  }
  if (args.c.json_out) std::printf("%s\n", json{{"deleted", args.ids}}.dump(2).c_str());
}

void run_stats(const Connection& c) {
  auto stub = v1::Srd::NewStub(channel(c));
  v1::StatsResponse response;
  check(stub->Stats(context(c).get(), {}, &response), c, "stats");
  if (c.json_out) {
    json methods = json::array();
    for (const auto& m : response.methods()) {
      json buckets = json::array();
      for (int b = 0; b < m.bucket_count_size(); ++b)
        buckets.push_back({{"le_ms", std::isinf(m.bucket_upper_ms(b)) ? json("inf") : json(m.bucket_upper_ms(b))},
                           {"count", m.bucket_count(b)}});
      methods.push_back({{"method", m.method()}, {"count", m.count()}, {"errors", m.errors()},
                         {"total_ms", m.total_ms()}, {"buckets", buckets}});
    }
    std::printf("%s\n", json{{"stored_shapes", response.stored_shapes()}, {"ingest_in_flight", response.ingest_in_flight()},
                             {"ingest_workers", response.ingest_workers()}, {"methods", methods}}.dump(2).c_str());
    return;
  }
  std::printf("%lld shapes stored, %d ingest workers, %d in flight\n", static_cast<long long>(response.stored_shapes()),
              response.ingest_workers(), response.ingest_in_flight());
  std::printf("%-14s %8s %7s %10s\n", "method", "count", "errors", "mean ms");
  for (const auto& m : response.methods())
    std::printf("%-14s %8lld %7lld %10.2f\n", m.method().c_str(), static_cast<long long>(m.count()),
                static_cast<long long>(m.errors()), m.count() ? m.total_ms() / m.count() : 0.0);
}

void run_health(const Connection& c) {
  auto stub = grpc::health::v1::Health::NewStub(channel(c));
  grpc::health::v1::HealthCheckResponse response;
  check(stub->Check(context(c).get(), {}, &response), c, "health");
  const std::string name_string = grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
  const char* name = name_string.c_str();
  if (c.json_out) std::printf("%s\n", json{{"status", name}}.dump().c_str());
  else std::printf("%s %s\n", c.server.c_str(), name);
  if (response.status() != grpc::health::v1::HealthCheckResponse::SERVING)
    throw Error(ErrorKind::kFailedPrecondition, c.server + " is not serving");
}

}  // namespace

MatchReport remote_match(const std::string& server, const ChannelOptions& security, const std::string& source,
                         const std::string& target, const MatchOptions& options, const std::vector<std::string>& through) {
  Connection c;
  c.server = server;
  c.security = security;
  auto stub = v1::Srd::NewStub(channel(c));
  v1::MatchRequest request;
  *request.mutable_source() = shape_ref(source);
  *request.mutable_target() = shape_ref(target);
  server::set_match_options(options, request);
  if (const std::optional<int> k = consensus_auto_k(through)) {  // --through auto[:K]
    request.set_consensus_auto(true);
    request.set_consensus_auto_k(*k);
  } else {
    for (const std::string& id : through) request.add_consensus_ids(id);
  }
  v1::MatchResponse r;
  check(stub->Match(context(c).get(), request, &r), c, "match " + source + " " + target);
  MatchReport report;
  report.source = source;
  report.target = target;
  report.method = options.method;
  for (const auto& p : r.extreme()) report.extreme.emplace_back(p.source(), p.target());
  for (const auto& p : r.sparse()) report.sparse.emplace_back(p.source(), p.target());
  if (options.dense) report.dense = std::vector<int>(r.dense().begin(), r.dense().end());
  report.cost = r.cost();
  report.distortion = r.distortion();
  report.srd_decided = r.srd_decided();
  report.mirrored = r.mirrored();
  if (r.has_chirality_margin()) report.chirality_margin = r.chirality_margin();
  if (r.has_orientation_consistency()) report.orientation_consistency = r.orientation_consistency();
  if (r.has_chirality_frame()) report.chirality_frame = r.chirality_frame();
  if (r.has_limb_frame()) report.limb_frame = r.limb_frame();
  report.limb_frame_replaced = r.limb_frame_replaced();
  report.zoomout_start = r.zoomout_start();
  if (!through.empty())
    report.consensus = ConsensusReport{
        r.consensus_through().empty() ? std::nullopt : std::optional(r.consensus_through()),
        r.consensus_support(), r.direct_support()};
  report.warnings.assign(r.warnings().begin(), r.warnings().end());
  report.timings_ms["match"]["total"] = r.match_ms();
  return report;
}

void add_service_commands(CLI::App& app) {
  auto* ingest = app.add_subcommand("ingest", "ingest mesh files and folders (recursive) into srd-server, resumably");
  auto ia = std::make_shared<IngestArgs>();
  ingest->add_option("PATH", ia->paths, "mesh files (.off .obj .ply) and folders")->required();
  ingest->add_option("--id", ia->id, "the shape id (one file only; default: the file name without extension)");
  ingest->add_flag("--replace", ia->replace, "recompute and overwrite stored ids instead of skipping them");
  add_connection_options(ingest, ia->c);
  ingest->callback([ia] { run_ingest(*ia); });

  auto* retrieve = app.add_subcommand("retrieve", "the k stored shapes closest to a stored id or a mesh file");
  auto ra = std::make_shared<RetrieveArgs>();
  retrieve->add_option("QUERY", ra->query, "stored shape id, or a mesh file")->required();
  retrieve->add_option("-k", ra->k, "answers")->capture_default_str();
  retrieve->add_option("--rerank", ra->rerank, "candidates reranked by match cost, exactly (0: in batches of 8 until decided)");
  retrieve->add_option("--distortion-weight", ra->distortion_weight,
                       "w in the score SRD cost + w * extreme distortion (default: the server's)")
      ->check(CLI::NonNegativeNumber);
  retrieve->add_option("--chirality", ra->chirality, enum_choices(kChiralityNames) + " (docs/design.md §3)")
      ->check(CLI::IsMember(enum_names(kChiralityNames)))->capture_default_str();
  add_connection_options(retrieve, ra->c);
  retrieve->callback([ra] { run_retrieve(*ra); });

  auto* list = app.add_subcommand("list", "stored shapes");
  auto la = std::make_shared<ListArgs>();
  list->add_option("--page-size", la->page_size, "shapes per request")->capture_default_str();
  add_connection_options(list, la->c);
  list->callback([la] { run_list(*la); });

  auto* get = app.add_subcommand("get", "a stored shape's summary");
  auto ga = std::make_shared<IdArgs>();
  get->add_option("ID", ga->ids, "shape ids")->required();
  get->add_flag("--features", ga->features, "also the features (JSON: extreme points, eigenvalues, warnings)");
  add_connection_options(get, ga->c);
  get->callback([ga] { run_get(*ga); });

  auto* del = app.add_subcommand("delete", "delete stored shapes");
  auto da = std::make_shared<IdArgs>();
  del->add_option("ID", da->ids, "shape ids")->required();
  add_connection_options(del, da->c);
  del->callback([da] { run_delete(*da); });

  auto* stats = app.add_subcommand("stats", "the server's request counts and latencies");
  auto sc = std::make_shared<Connection>();
  add_connection_options(stats, *sc);
  stats->callback([sc] { run_stats(*sc); });

  auto* health = app.add_subcommand("health", "gRPC health check of srd-server (exit 0 when SERVING)");
  auto hc = std::make_shared<Connection>();
  add_connection_options(health, *hc);
  health->callback([hc] { run_health(*hc); });
}

}  // namespace srd::cli
