// The bad-input table of docs/hardening.md (issue 19), one row per test: meshes, RPC fields,
// ids, sizes, deadlines, tokens, certificates and listen addresses, each with the gRPC code and
// (a part of) the message it gets. Server configurations the server refuses are rows too: their
// srd::Error is mapped by server::grpc_code, as a handler's would be. Each row prints
// "| area | input | CODE | message |", the table's line.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/shapes.hpp"
#include "server/server.hpp"
#include "server/status.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/test_certificates.hpp"

namespace srd {
namespace {

using test::context;
constexpr const char* kToken = "bad-input-table-token-0123456789";

// The servers and files the rows use, made once.
struct World {
  test::TempDir dir;
  std::unique_ptr<server::Server> plain;  // plaintext, loopback, small limits
  std::unique_ptr<server::Server> tls;    // TLS with a token
  std::unique_ptr<server::Server> mtls;   // mutual TLS
  test::TestCertificates certs;
  std::string tokens;

  World() {
    server::ServerOptions o = test::quiet_options(dir.sub("plain"));
    o.max_vertices = 5000;
    o.max_message_bytes = 1 << 20;
    plain = std::make_unique<server::Server>(o);
    certs = test::make_certificates(dir.path());
    tokens = test::write_file(dir.sub("tokens"), std::string(kToken) + "\n");
    server::ServerOptions t = test::quiet_options(dir.sub("tls"));
    t.tls_cert_file = certs.server_cert, t.tls_key_file = certs.server_key, t.auth_token_file = tokens;
    tls = std::make_unique<server::Server>(t);
    server::ServerOptions m = test::quiet_options(dir.sub("mtls"));
    m.tls_cert_file = certs.server_cert, m.tls_key_file = certs.server_key, m.tls_client_ca_file = certs.client_cert;
    mtls = std::make_unique<server::Server>(m);
    v1::IngestRequest r;
    r.set_id("stored");
    *r.mutable_mesh() = test::mesh_message(icosphere(3));
    v1::IngestResponse response;
    const grpc::Status s = stub()->Ingest(context().get(), r, &response);
    if (!s.ok()) throw std::runtime_error("ingest of the stored shape: " + s.error_message());
  }

  std::unique_ptr<v1::Srd::Stub> stub() const { return test::stub_for(plain->address()); }

  // A stub on a TLS channel to `server` trusting `ca`, with a client certificate when given.
  static std::unique_ptr<v1::Srd::Stub> tls_stub(const server::Server& server, const std::string& ca,
                                                 const std::string& cert = "", const std::string& key = "") {
    auto read = [](const std::string& path) {
      std::ifstream in(path);
      return std::string(std::istreambuf_iterator<char>(in), {});
    };
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = read(ca);
    if (!cert.empty()) ssl.pem_cert_chain = read(cert), ssl.pem_private_key = read(key);
    return v1::Srd::NewStub(grpc::CreateChannel(server.address(), grpc::SslCredentials(ssl)));
  }

  // The options of a TLS server at a fresh store, to be spoiled by a row.
  server::ServerOptions tls_options(const std::string& name) const {
    server::ServerOptions o = test::quiet_options(dir.sub(name));
    o.tls_cert_file = certs.server_cert, o.tls_key_file = certs.server_key;
    return o;
  }
};

World* g_world = nullptr;  // made by the first row that needs it, removed after the last test

World& world() {
  if (!g_world) g_world = new World;
  return *g_world;
}

class WorldTeardown : public ::testing::Environment {
 public:
  void TearDown() override {
    delete g_world;
    g_world = nullptr;
  }
};
[[maybe_unused]] ::testing::Environment* const kWorldTeardown = ::testing::AddGlobalTestEnvironment(new WorldTeardown);

// --- requests ------------------------------------------------------------------------------

grpc::Status ingest(const v1::Mesh& mesh, const std::string& id = "bad") {
  v1::IngestRequest r;
  r.set_id(id);
  *r.mutable_mesh() = mesh;
  v1::IngestResponse response;
  return world().stub()->Ingest(context().get(), r, &response);
}

grpc::Status ingest_file(const std::string& data, v1::MeshFormat format) {
  v1::Mesh mesh;
  mesh.mutable_file()->set_data(data);
  mesh.mutable_file()->set_format(format);
  mesh.mutable_file()->set_name("input");
  return ingest(mesh);
}

grpc::Status ingest_triangles(std::vector<double> vertices, std::vector<int> faces) {
  v1::Mesh mesh;
  for (double x : vertices) mesh.mutable_triangles()->add_vertices(x);
  for (int f : faces) mesh.mutable_triangles()->add_faces(f);
  return ingest(mesh);
}

grpc::Status match(const std::function<void(v1::MatchRequest&)>& set) {
  v1::MatchRequest m;
  m.mutable_source()->set_id("stored");
  m.mutable_target()->set_id("stored");
  set(m);
  v1::MatchResponse response;
  return world().stub()->Match(context().get(), m, &response);
}

grpc::Status retrieve_k(int k) {
  v1::RetrieveRequest q;
  q.mutable_query()->set_id("stored");
  q.set_k(k);
  v1::RetrieveResponse response;
  return world().stub()->Retrieve(context().get(), q, &response);
}

// List on the token server with these authorization headers.
grpc::Status list_with(const std::vector<std::string>& authorization) {
  auto stub = World::tls_stub(*world().tls, world().certs.server_cert);
  auto ctx = context(20);
  for (const auto& a : authorization) ctx->AddMetadata("authorization", a);
  v1::ListResponse response;
  return stub->List(ctx.get(), {}, &response);
}

grpc::Status list_on(v1::Srd::Stub& stub) {
  v1::ListResponse response;
  return stub.List(context(20).get(), {}, &response);
}

// A server that refuses `options`: its srd::Error as the status a handler would answer.
grpc::Status start(const server::ServerOptions& options) {
  try {
    server::Server s(options);
  } catch (const Error& e) {
    return grpc::Status(server::grpc_code(e.kind()), e.what());
  }
  return grpc::Status::OK;
}

std::string text_file(const std::string& name, const std::string& text) {
  return test::write_file(world().dir.sub(name), text);
}

// A TLS server whose --auth-token-file `name`.txt holds `tokens`.
grpc::Status start_with_token_file(const std::string& name, const std::string& tokens) {
  server::ServerOptions o = world().tls_options(name);
  o.auth_token_file = text_file(name + ".txt", tokens);
  return start(o);
}

// --- the table -----------------------------------------------------------------------------

struct Row {
  std::string name;   // the test's name
  std::string area;   // meshes, RPC fields, ids, sizes, deadlines, tokens, certificates, listen
  std::string input;  // what is wrong, as the table says it
  grpc::StatusCode code;
  std::string message;  // a part of the message
  std::function<grpc::Status()> run;
};

void PrintTo(const Row& row, std::ostream* os) { *os << row.name; }

const char* kTriangle = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n";

// The meshes of Ingest, as file bytes or arrays.
std::vector<Row> mesh_rows() {
  using C = grpc::StatusCode;
  return {
      // Meshes (Ingest of file bytes or arrays).
      {"OffIndexOutOfRange", "meshes", "OFF face naming vertex 7 of 3", C::INVALID_ARGUMENT,
       "input:6: face 0 has vertex index 7, mesh has 3 vertices",
       [] { return ingest_file(std::string(kTriangle) + "3 0 1 7\n", v1::MESH_FORMAT_OFF); }},
      {"OffNegativeIndex", "meshes", "OFF face with index -1", C::INVALID_ARGUMENT,
       "input:6: face 0 has vertex index -1, mesh has 3 vertices",
       [] { return ingest_file(std::string(kTriangle) + "3 0 -1 2\n", v1::MESH_FORMAT_OFF); }},
      {"OffHugeCounts", "meshes", "OFF header claiming 10^12 vertices", C::INVALID_ARGUMENT,
       "input:2: vertex count 1000000000000 is too large",
       [] { return ingest_file("OFF\n1000000000000 1 0\n0 0 0\n", v1::MESH_FORMAT_OFF); }},
      {"OffNanCoordinate", "meshes", "OFF vertex 'nan 0 0'", C::INVALID_ARGUMENT,
       "input:3: vertex 0 has a non-finite coordinate",
       [] { return ingest_file("OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", v1::MESH_FORMAT_OFF); }},
      {"OffHugeCoordinates", "meshes", "OFF vertices at 1e308", C::INVALID_ARGUMENT,
       "mesh area overflows a double: coordinates are too large",
       [] { return ingest_file("OFF\n3 1 0\n1e308 0 0\n0 1e308 0\n0 0 1e308\n3 0 1 2\n", v1::MESH_FORMAT_OFF); }},
      {"OffTruncated", "meshes", "OFF file cut after 2 of 3 vertices", C::INVALID_ARGUMENT,
       "input: file truncated in vertex 2 of 3",
       [] { return ingest_file("OFF\n3 1 0\n0 0 0\n1 0 0\n", v1::MESH_FORMAT_OFF); }},
      {"OffEmpty", "meshes", "OFF with 0 vertices and 0 faces", C::INVALID_ARGUMENT,
       "mesh is empty: no vertices and no faces", [] { return ingest_file("OFF\n0 0 0\n", v1::MESH_FORMAT_OFF); }},
      {"OffNonManifoldEdge", "meshes", "three triangles on one edge", C::INVALID_ARGUMENT,
       "face 2 uses edge (0, 1), which already has two faces: non-manifold edge",
       [] {
         return ingest_file("OFF\n5 3 0\n0 0 0\n1 0 0\n0 1 0\n0 -1 0\n0 0 1\n3 0 1 2\n3 1 0 3\n3 0 1 4\n",
                            v1::MESH_FORMAT_OFF);
       }},
      {"PlyRandomBytes", "meshes", "1 KiB of random bytes as PLY", C::INVALID_ARGUMENT,
       "input:1: not a PLY file: the first line must be 'ply'",
       [] {
         std::string bytes(1024, '\0');
         uint32_t x = 12345;
         for (char& c : bytes) c = static_cast<char>((x = x * 1664525 + 1013904223) >> 24);
         return ingest_file(bytes, v1::MESH_FORMAT_PLY);
       }},
      {"PlyBinaryTruncated", "meshes", "binary PLY cut inside the vertex list", C::INVALID_ARGUMENT,
       "input: file truncated in vertex 1 of 3",
       [] {
         const std::string header =
             "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
         return ingest_file(header + std::string(20, '\0'), v1::MESH_FORMAT_PLY);
       }},
      {"ObjIndexZero", "meshes", "OBJ face with index 0 (OBJ counts from 1)", C::INVALID_ARGUMENT,
       "input:4: face 0 has vertex index 0 (OBJ indices start at 1)",
       [] { return ingest_file("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", v1::MESH_FORMAT_OBJ); }},
      {"FileWithoutFormat", "meshes", "MeshFile with MESH_FORMAT_UNSPECIFIED", C::INVALID_ARGUMENT,
       "bad: mesh file without a format", [] { return ingest_file(kTriangle, v1::MESH_FORMAT_UNSPECIFIED); }},
      {"TrianglesCoordinatesNotTriples", "meshes", "TriangleMesh with 7 coordinates", C::INVALID_ARGUMENT,
       "bad: 7 vertex coordinates, not a multiple of 3",
       [] {
         return ingest_triangles({0, 0, 0, 1, 0, 0, 1}, {});
       }},
      {"TrianglesInfiniteCoordinate", "meshes", "TriangleMesh vertex at +inf", C::INVALID_ARGUMENT,
       "bad: vertex 1 has a non-finite coordinate",
       [] {
         return ingest_triangles({0, 0, 0, HUGE_VAL, 0, 0, 0, 1, 0}, {0, 1, 2});
       }},
      {"TrianglesIndexOutOfRange", "meshes", "TriangleMesh face naming vertex 3 of 3", C::INVALID_ARGUMENT,
       "bad: face 0 has vertex index 3, mesh has 3 vertices",
       [] {
         return ingest_triangles({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 3});
       }},
      {"SingleTriangle", "meshes", "one triangle (too small for features)", C::INVALID_ARGUMENT,
       "laplacian_spectrum: num_eigenpairs is 20, it must be in [1, 2] for 3 vertices",
       [] {
         return ingest_triangles({0, 0, 0, 1, 0, 0, 0, 1, 0}, {0, 1, 2});
       }},
  };
}

// Sizes, then ids.
std::vector<Row> size_and_id_rows() {
  using C = grpc::StatusCode;
  return {
      // Sizes.
      {"TooManyVertices", "sizes", "6000 vertices, the server's --max-vertices 5000", C::RESOURCE_EXHAUSTED,
       "bad: 6000 vertices, the server's limit is 5000",
       [] {
         return ingest_triangles(std::vector<double>(3 * 6000, 0.0), {0, 1, 2});
       }},
      {"MessageTooLarge", "sizes", "a 2 MiB request, the server's limit 1 MiB", C::RESOURCE_EXHAUSTED,
       "Received message larger than max (2097181 vs. 1048576)",
       [] { return ingest_file(std::string(2 << 20, ' '), v1::MESH_FORMAT_OFF); }},
      {"RetrieveKTooLarge", "sizes", "Retrieve k = 101 (--max-k 100)", C::INVALID_ARGUMENT,
       "k must be in [1, 100], got 101", [] { return retrieve_k(101); }},
      {"ConsensusTooMany", "sizes", "Match with 65 consensus_ids (--max-consensus-ids 64)", C::INVALID_ARGUMENT,
       "at most 64 consensus_ids, got 65",
       [] {
         return match([](v1::MatchRequest& m) {
           for (int i = 0; i < 65; ++i) m.add_consensus_ids(std::string("c").append(std::to_string(i)));  // not "c" + …: GCC 12 -Wrestrict false positive
         });
       }},
      // Ids.
      {"IdEmpty", "ids", "Ingest id ''", C::INVALID_ARGUMENT, "a shape id has 1 to 200 bytes",
       [] { return ingest(test::mesh_message(icosphere(2)), ""); }},
      {"IdTooLong", "ids", "Ingest id of 201 bytes", C::INVALID_ARGUMENT, "a shape id has 1 to 200 bytes",
       [] { return ingest(test::mesh_message(icosphere(2)), std::string(201, 'a')); }},
      {"IdControlCharacter", "ids", "Ingest id 'a\\nb'", C::INVALID_ARGUMENT, "shape id 'a\nb' has a control character",
       [] { return ingest(test::mesh_message(icosphere(2)), "a\nb"); }},
      {"IdAlreadyStored", "ids", "Ingest of a stored id without replace or skip_existing", C::FAILED_PRECONDITION,
       "stored is already stored (replace or skip_existing)",
       [] { return ingest(test::mesh_message(icosphere(2)), "stored"); }},
      {"GetUnknownId", "ids", "Get of an id never stored", C::NOT_FOUND, "no shape 'nobody'",
       [] {
         v1::GetRequest g;
         g.set_id("nobody");
         v1::GetResponse r;
         return world().stub()->Get(context().get(), g, &r);
       }},
      {"DeleteUnknownId", "ids", "Delete of an id never stored", C::NOT_FOUND, "no shape 'nobody'",
       [] {
         v1::DeleteRequest d;
         d.set_id("nobody");
         v1::DeleteResponse r;
         return world().stub()->Delete(context().get(), d, &r);
       }},
      {"MatchUnknownTarget", "ids", "Match with an unknown target id", C::NOT_FOUND, "target: no shape 'nobody'",
       [] { return match([](v1::MatchRequest& m) { m.mutable_target()->set_id("nobody"); }); }},
      {"ConsensusNamesSource", "ids", "Match consensus_ids naming the source", C::INVALID_ARGUMENT,
       "consensus_ids must not name the source or the target ('stored')",
       [] { return match([](v1::MatchRequest& m) { m.add_consensus_ids("stored"); }); }},
  };
}

// RPC fields, then deadlines.
std::vector<Row> rpc_field_and_deadline_rows() {
  using C = grpc::StatusCode;
  return {
      // RPC fields.
      {"IngestWithoutMesh", "RPC fields", "Ingest without a mesh", C::INVALID_ARGUMENT, "bad: no mesh given",
       [] { return ingest(v1::Mesh{}); }},
      {"MatchWithoutSource", "RPC fields", "Match without a source", C::INVALID_ARGUMENT, "no source given",
       [] { return match([](v1::MatchRequest& m) { m.clear_source(); }); }},
      {"MatchMethodUnknown", "RPC fields", "Match method 8 (not in the enum)", C::INVALID_ARGUMENT,
       "unknown match method 8",
       [] { return match([](v1::MatchRequest& m) { m.set_method(static_cast<v1::MatchMethod>(8)); }); }},
      {"RetrieveKZero", "RPC fields", "Retrieve k = 0", C::INVALID_ARGUMENT, "k must be in [1, 100], got 0",
       [] { return retrieve_k(0); }},
      {"ListNegativePageSize", "RPC fields", "List page_size = -1", C::INVALID_ARGUMENT,
       "page_size must not be negative",
       [] {
         v1::ListRequest l;
         l.set_page_size(-1);
         v1::ListResponse r;
         return world().stub()->List(context().get(), l, &r);
       }},
      // Deadlines.
      {"DeadlineAlreadyPassed", "deadlines", "Ingest whose deadline passed before it was sent", C::DEADLINE_EXCEEDED,
       "Deadline Exceeded",
       [] {
         v1::IngestRequest r;
         r.set_id("late");
         *r.mutable_mesh() = test::mesh_message(icosphere(3));
         auto ctx = std::make_unique<grpc::ClientContext>();
         ctx->set_deadline(std::chrono::system_clock::now() - std::chrono::seconds(1));
         v1::IngestResponse response;
         return world().stub()->Ingest(ctx.get(), r, &response);
       }},
      {"DeadlineShorterThanTheWork", "deadlines", "Match with a dense map and a 1 ms deadline", C::DEADLINE_EXCEEDED,
       "Deadline Exceeded",
       [] {
         v1::MatchRequest m;
         m.mutable_source()->set_id("stored");
         m.mutable_target()->mutable_mesh()->CopyFrom(test::mesh_message(icosphere(3)));
         m.set_dense(true);
         auto ctx = std::make_unique<grpc::ClientContext>();
         ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(1));
         v1::MatchResponse response;
         return world().stub()->Match(ctx.get(), m, &response);
       }},
  };
}

// Tokens and certificates (TLS servers).
std::vector<Row> credential_rows() {
  using C = grpc::StatusCode;
  return {
      // Tokens (a TLS server with --auth-token-file).
      {"TokenMissing", "tokens", "List without an authorization header", C::UNAUTHENTICATED,
       "no token: this server needs 'authorization: Bearer TOKEN' (srd --token-file FILE or SRD_TOKEN)",
       [] { return list_with({}); }},
      {"TokenWrong", "tokens", "List with a token not in the file", C::UNAUTHENTICATED, "invalid token",
       [] { return list_with({"Bearer bad-input-table-token-0123456780"}); }},
      {"TokenPrefixOnly", "tokens", "List with the token's first 20 characters", C::UNAUTHENTICATED, "invalid token",
       [] { return list_with({"Bearer " + std::string(kToken).substr(0, 20)}); }},
      {"TokenNotBearer", "tokens", "authorization: Basic ...", C::UNAUTHENTICATED,
       "the authorization header is not 'Bearer TOKEN'", [] { return list_with({std::string("Basic ") + kToken}); }},
      {"TokenTwice", "tokens", "two authorization headers", C::UNAUTHENTICATED, "more than one authorization header",
       [] {
         return list_with({std::string("Bearer ") + kToken, std::string("Bearer ") + kToken});
       }},
      {"TokenFileEmpty", "tokens", "--auth-token-file with only a comment", C::INVALID_ARGUMENT,
       "holds no token (one per line; '#' starts a comment)",
       [] { return start_with_token_file("empty-tokens", "# nothing\n\n"); }},
      {"TokenFileShortToken", "tokens", "--auth-token-file holding a 5-character token", C::INVALID_ARGUMENT,
       "line 1: a token has 16 to 4096 characters, this one 5",
       [] { return start_with_token_file("short-tokens", "abcde\n"); }},
      {"TokenFileSpace", "tokens", "--auth-token-file with a space inside a token", C::INVALID_ARGUMENT,
       "line 2: a token is printable ASCII without spaces",
       [] { return start_with_token_file("space-tokens", "# ok\nabcdefgh ijklmnopqrstu\n"); }},
      {"TokenWithoutTls", "tokens", "--auth-token-file without --tls-cert", C::FAILED_PRECONDITION,
       "token authentication needs TLS (--tls-cert, --tls-key): a bearer token over plaintext can be read on the wire",
       [] {
         server::ServerOptions o = test::quiet_options(world().dir.sub("plain-tokens"));
         o.auth_token_file = world().tokens;
         return start(o);
       }},
      // Certificates.
      {"CertificateNotPem", "certificates", "--tls-cert holding text", C::INVALID_ARGUMENT, "holds no PEM certificate",
       [] {
         server::ServerOptions o = world().tls_options("not-pem");
         o.tls_cert_file = text_file("not-pem.crt", "hello\n");
         return start(o);
       }},
      {"CertificateMissingFile", "certificates", "--tls-cert naming no file", C::NOT_FOUND,
       "cannot read TLS certificate ",
       [] {
         server::ServerOptions o = world().tls_options("missing-cert");
         o.tls_cert_file = world().dir.sub("nothing.crt");
         return start(o);
       }},
      {"KeyOfAnotherCertificate", "certificates", "--tls-key of another certificate", C::INVALID_ARGUMENT,
       "does not belong to the certificate ",
       [] {
         server::ServerOptions o = world().tls_options("other-key");
         o.tls_key_file = world().certs.other_key;
         return start(o);
       }},
      {"KeyNotPem", "certificates", "--tls-key holding a certificate", C::INVALID_ARGUMENT,
       "holds no unencrypted PEM private key",
       [] {
         server::ServerOptions o = world().tls_options("cert-as-key");
         o.tls_key_file = world().certs.server_cert;
         return start(o);
       }},
      {"CertificateWithoutKey", "certificates", "--tls-cert without --tls-key", C::INVALID_ARGUMENT,
       "TLS needs both --tls-cert and --tls-key",
       [] {
         server::ServerOptions o = world().tls_options("no-key");
         o.tls_key_file.clear();
         return start(o);
       }},
      {"ClientCaWithoutTls", "certificates", "--tls-client-ca without --tls-cert", C::INVALID_ARGUMENT,
       "a client CA (--tls-client-ca) needs the server's own --tls-cert and --tls-key",
       [] {
         server::ServerOptions o = test::quiet_options(world().dir.sub("ca-only"));
         o.tls_client_ca_file = world().certs.client_cert;
         return start(o);
       }},
      {"PlaintextClientToTls", "certificates", "a plaintext client to a TLS server", C::UNAVAILABLE,
       "failed to connect to all addresses", [] { return list_on(*test::stub_for(world().tls->address())); }},
      {"ClientTrustsAnotherCa", "certificates", "a client whose --tls-ca did not sign the server's certificate",
       C::UNAVAILABLE, "certificate verify failed",
       [] { return list_on(*World::tls_stub(*world().mtls, world().certs.other_cert)); }},
      {"MutualTlsWithoutClientCertificate", "certificates", "mutual TLS, no client certificate", C::UNAVAILABLE,
       "failed to connect to all addresses",
       [] { return list_on(*World::tls_stub(*world().mtls, world().certs.server_cert)); }},
      {"MutualTlsForeignClientCertificate", "certificates", "mutual TLS, a client certificate the CA did not sign",
       C::UNAVAILABLE, "failed to connect to all addresses",
       [] {
         return list_on(*World::tls_stub(*world().mtls, world().certs.server_cert, world().certs.other_cert,
                                         world().certs.other_key));
       }},
  };
}

// Listen addresses.
std::vector<Row> listen_rows() {
  using C = grpc::StatusCode;
  return {
      // Listen addresses.
      {"PlaintextWildcardListen", "listen", "plaintext listen on 0.0.0.0 without --insecure", C::FAILED_PRECONDITION,
       "refusing to listen on 0.0.0.0:0 without TLS: give --tls-cert and --tls-key, or --insecure to serve plaintext "
       "beyond this machine",
       [] {
         server::ServerOptions o = test::quiet_options(world().dir.sub("wildcard"));
         o.listen = "0.0.0.0:0";
         return start(o);
       }},
      {"PlaintextExternalListen", "listen", "plaintext listen on [::] without --insecure", C::FAILED_PRECONDITION,
       "refusing to listen on [::]:0 without TLS: give --tls-cert and --tls-key, or --insecure to serve plaintext "
       "beyond this machine",
       [] {
         server::ServerOptions o = test::quiet_options(world().dir.sub("wildcard6"));
         o.listen = "[::]:0";
         return start(o);
       }},
  };
}

// Every row, in the order above.
std::vector<Row> rows() {
  std::vector<Row> all;
  for (auto part : {mesh_rows, size_and_id_rows, rpc_field_and_deadline_rows, credential_rows, listen_rows})
    for (Row& row : part()) all.push_back(std::move(row));
  return all;
}

const char* code_name(grpc::StatusCode code) {
  static const char* names[] = {
      "OK",        "CANCELLED",      "UNKNOWN",           "INVALID_ARGUMENT",   "DEADLINE_EXCEEDED",
      "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
      "ABORTED",   "OUT_OF_RANGE",   "UNIMPLEMENTED",     "INTERNAL",           "UNAVAILABLE",
      "DATA_LOSS", "UNAUTHENTICATED"};
  return names[code];
}

class BadInput : public ::testing::TestWithParam<Row> {};

TEST_P(BadInput, GetsItsCodeAndMessage) {
  const Row& row = GetParam();
  const grpc::Status s = row.run();
  std::string message = s.error_message();
  for (char& c : message)
    if (c == '\n' || c == '|') c = ' ';
  std::printf("| %s | %s | %s | %s |\n", row.area.c_str(), row.input.c_str(), code_name(s.error_code()),
              message.c_str());
  EXPECT_EQ(s.error_code(), row.code) << s.error_message();
  EXPECT_NE(s.error_message().find(row.message), std::string::npos) << s.error_message();
}

TEST(BadInputTable, HasAtLeastThirtyRowsWithUniqueNames) {
  const std::vector<Row> all = rows();
  EXPECT_GE(all.size(), 30u);
  std::set<std::string> names;
  for (const auto& r : all) EXPECT_TRUE(names.insert(r.name).second) << r.name;
}

INSTANTIATE_TEST_SUITE_P(Table, BadInput, ::testing::ValuesIn(rows()),
                         [](const ::testing::TestParamInfo<Row>& info) { return info.param.name; });

}  // namespace
}  // namespace srd
