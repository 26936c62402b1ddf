#include "server/server.hpp"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include "core/error.hpp"
#include "server/auth.hpp"
#include "server/callback_service.hpp"
#include "server/feature_pool.hpp"
#include "server/http_api.hpp"
#include "server/request_stats.hpp"
#include "server/shape_service.hpp"

namespace srd::server {

// The server's parts in construction order (destroyed in reverse, after ~Server has drained
// them): the store, the service logic over it, the feature pool, the request stats, the gRPC
// surface over the three, the gRPC server, and the HTTP listener over the service and the store
// (which reads the stored meshes; the service has no call for them).
struct Server::Impl {
  explicit Impl(ServerOptions o)
      : options(std::move(o)), store(options.db_path, feature_parameters(options.features)), service(store, options),
        pool(options.ingest_workers, options.max_in_flight), callbacks(service, pool, stats) {
    if (options.stream_window < 1 || options.max_in_flight < 1)
      throw invalid_argument("stream_window and max_in_flight must be at least 1");
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    grpc::ServerBuilder builder;
    builder.AddListeningPort(options.listen, server_credentials(options), &port);
    builder.SetMaxReceiveMessageSize(options.max_message_bytes);
    builder.SetMaxSendMessageSize(options.max_message_bytes);
    builder.RegisterService(&callbacks);
    server = builder.BuildAndStart();
    if (!server || port == 0) throw Error(ErrorKind::kFailedPrecondition, "cannot listen on " + options.listen);
    if (!options.http_listen.empty()) http = std::make_unique<HttpApi>(service, store, options);
  }

  ServerOptions options;
  ShapeStore store;
  ShapeService service;
  FeaturePool pool;
  RequestStats stats;
  SrdCallbackService callbacks;
  int port = 0;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<HttpApi> http;
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

Server::~Server() {
  // No new calls; running ones get the grace period, then are cancelled; queued feature
  // computations still finish (they own their reactors), then the store closes. The HTTP
  // listener stops first: it answers no new request and waits for the running ones.
  impl_->http.reset();
  impl_->server->Shutdown(std::chrono::system_clock::now() + impl_->options.shutdown_grace);
  impl_->pool.wait_idle();
  impl_->server->Wait();
}

int Server::port() const { return impl_->port; }

std::string Server::address() const {
  const std::string& listen = impl_->options.listen;
  return listen.substr(0, listen.rfind(':')) + ":" + std::to_string(impl_->port);
}

std::string Server::http_address() const { return impl_->http ? impl_->http->address() : std::string(); }

}  // namespace srd::server
