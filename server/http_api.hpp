#pragma once
// The viewer's HTTP surface of srd-server (issue 20, docs/viewer.md, docs/design.md §6, the viewer): the page
// (static files embedded in the binary, server/viewer/) and a read-only JSON API over the same
// ShapeService the gRPC calls use — each endpoint builds the srd.v1 request, calls the service
// in-process and converts its answer to JSON; nothing is matched or ranked here.
//
//   GET /api/shapes                         the stored shapes (List, every page)
//   GET /api/shapes/{id}                    summary, extreme points, eigenvalues (Get with features)
//   GET /api/shapes/{id}/mesh               the normalised (prepared) mesh, binary (format below),
//                                           ?format=json for JSON
//   GET /api/shapes/{id}/srd?tuple=i|a,b,c,d  the k × k SRD of an extreme tuple (cyclic tuple i,
//                                           or extreme positions a,b,c,d)
//   GET /api/match?source=&target=[&chirality=same|mirror|any][&dense=0|1][&method=paper|exhaustive|partial]
//   GET /api/retrieve?query=[&k=][&chirality=]
//
// Errors are JSON {"error": reason}: 400 for bad parameters (unknown names too), 404 for unknown
// ids or paths, 401 without a valid token, 409 for a shape stored with other parameters or
// without the data asked, 500 otherwise. Vertex ids are INPUT vertex ids as in the Match RPC;
// the mesh carries its prepared → input map to place them.
//
// Security follows the gRPC listener's (server/auth.hpp): with --tls-cert/--tls-key it serves
// HTTPS with the same certificate (and client CA); with tokens every /api/ request needs
// "Authorization: Bearer TOKEN", checked by BearerTokenProcessor::accepts (the same constant-time
// comparison); a plaintext listen beyond loopback needs --insecure. The static files hold no
// data and are served without a token.
//
// Mesh binary format (little-endian): "SRDM", uint32 version (1), uint32 V, uint32 F, then
// V × 3 float32 positions, F × 3 uint32 faces, V int32 input vertex ids (prepared → input).

#include <memory>
#include <string>

namespace srd::server {

class ShapeService;
class ShapeStore;
struct ServerOptions;

class HttpApi {
 public:
  // Binds options.http_listen (port 0 picks a free one) and serves on its own threads until
  // destroyed. `service` and `store` must outlive it. Throws srd::Error: kFailedPrecondition when
  // it cannot listen or for a plaintext non-loopback listen without `insecure`.
  HttpApi(const ShapeService& service, const ShapeStore& store, const ServerOptions& options);
  ~HttpApi();  // stops accepting, waits for running requests
  HttpApi(const HttpApi&) = delete;
  HttpApi& operator=(const HttpApi&) = delete;

  std::string address() const;  // "host:port" with the bound port
  bool tls() const;             // HTTPS

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace srd::server
