#pragma once
// Shared by the viewer's tests (viewer_api_test, viewer_browser_test): srd-server started with
// --http on 127.0.0.1:0 — both bound addresses read from its "listening" and "http" stdout lines —
// holding four generated shapes (two poses of the chiral humanoid, the mirror of the first, a
// sphere) ingested over gRPC.

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"

namespace srd::test {

struct ViewerServer {
  pid_t pid = -1;
  std::string grpc_address;
  std::string http_address;  // host:port
  int http_port = 0;
};

// build/server/srd-server with `args`; waits (60 s at most) for its "listening" and "http" lines.
inline ViewerServer start_viewer_server(const std::vector<std::string>& args) {
  const auto [pid, text] = spawn_reading_lines("srd-server", args, 2);
  ViewerServer s;
  s.pid = pid;
  const std::size_t l = text.find("listening "), h = text.find("\nhttp ");
  if (l != 0 || h == std::string::npos) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    throw std::runtime_error("srd-server --http did not start: '" + text + "'");
  }
  s.grpc_address = text.substr(10, text.find('\n') - 10);
  s.http_address = text.substr(h + 6, text.find('\n', h + 1) - h - 6);
  s.http_port = std::stoi(s.http_address.substr(s.http_address.rfind(':') + 1));
  return s;
}

// The four shapes' ids, in the order ingested.
inline const std::vector<std::string>& viewer_shape_ids() {
  static const std::vector<std::string> ids = {"humanoid-0", "humanoid-1", "mirror-0", "sphere-0"};
  return ids;
}

// Ingests the four shapes over gRPC (dense data kept: the server's default options).
inline void ingest_viewer_shapes(const std::string& grpc_address) {
  auto stub = stub_for(grpc_address);
  for (const NamedMesh& m : generated_set(2)) {
    const auto& ids = viewer_shape_ids();
    if (std::find(ids.begin(), ids.end(), m.id) == ids.end()) continue;
    v1::IngestRequest request;
    request.set_id(m.id);
    *request.mutable_mesh() = mesh_message(m.mesh);
    v1::IngestResponse response;
    const grpc::Status status = stub->Ingest(context().get(), request, &response);
    if (!status.ok()) throw std::runtime_error("ingest " + m.id + ": " + status.error_message());
  }
}

// SIGTERM and the exit code (0 after a graceful drain).
inline int stop_viewer_server(ViewerServer& s) {
  if (s.pid <= 0) return 0;
  kill(s.pid, SIGTERM);
  const int code = wait_exit(s.pid, 30);
  s.pid = -1;
  return code;
}

}  // namespace srd::test
