#pragma once
// Shared by the server tests and the server benchmark: a temporary directory, meshes as proto
// messages, a client stub with a deadline, and the generated shape set of the retrieval tests.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/server.hpp"
#include "srd/v1/srd.grpc.pb.h"

namespace srd::test {

class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "srd-server-test-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  std::string path() const { return path_.string(); }
  std::string sub(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

inline v1::Mesh mesh_message(const Mesh& mesh) {
  v1::Mesh out;
  *out.mutable_triangles() = server::to_proto(mesh);
  return out;
}

// The two Match responses give the same extreme correspondences, pair by pair.
inline void expect_same_extremes(const v1::MatchResponse& a, const v1::MatchResponse& b) {
  ASSERT_EQ(a.extreme_size(), b.extreme_size());
  for (int i = 0; i < a.extreme_size(); ++i) {
    EXPECT_EQ(a.extreme(i).source(), b.extreme(i).source());
    EXPECT_EQ(a.extreme(i).target(), b.extreme(i).target());
  }
}

// The median over the source sparse points of |x_t(match) − x_t(same id)| / height: the posed
// humanoids share connectivity, so vertex i corresponds to vertex i.
inline double median_sparse_error(const v1::MatchResponse& m, const Mesh& target) {
  std::vector<double> errors;
  for (const auto& c : m.sparse())
    errors.push_back((target.vertices.row(c.target()) - target.vertices.row(c.source())).norm());
  std::sort(errors.begin(), errors.end());
  const double height = target.vertices.col(2).maxCoeff() - target.vertices.col(2).minCoeff();
  return errors.empty() ? 1e9 : errors[errors.size() / 2] / height;
}

// A test server's options: a store at `db`, 127.0.0.1:0, no per-request log lines.
inline server::ServerOptions quiet_options(const std::string& db) {
  server::ServerOptions o;
  o.db_path = db;
  o.log_requests = false;
  return o;
}

inline std::unique_ptr<v1::Srd::Stub> stub_for(const std::string& address) {
  return v1::Srd::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

// A context with a deadline, so a hung server fails the test instead of hanging it.
inline std::unique_ptr<grpc::ClientContext> context(int seconds = 120) {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(seconds));
  return ctx;
}

struct NamedMesh {
  std::string id;
  std::string shape_class;  // "humanoid", "mirror", "sphere", "torus"
  Mesh mesh;
};

// Each stored id's retrieval vector with the server's default weights, from its stored features
// (Get with include_features).
inline std::map<std::string, std::vector<float>> stored_vectors(v1::Srd::Stub& stub, const std::vector<std::string>& ids) {
  std::map<std::string, std::vector<float>> vectors;
  for (const std::string& id : ids) {
    v1::GetRequest request;
    request.set_id(id);
    request.set_include_features(true);
    v1::GetResponse response;
    EXPECT_TRUE(stub.Get(context().get(), request, &response).ok()) << id;
    vectors[id] = retrieval_vector(server::from_proto(response.record().features()), RetrievalOptions{}.weights);
  }
  return vectors;
}

// One server's Retrieve distances from `query` to every shape of `collection` with its default
// collection re-rank (core collection_reranked_distances; the pool in (raw distance, id) order),
// as (distance, id) pairs, nearest first.
inline std::vector<std::pair<double, std::string>> reranked_distances(
    const std::vector<float>& query, const std::map<std::string, std::vector<float>>& collection) {
  std::vector<std::pair<double, std::string>> by_raw;
  for (const auto& [id, v] : collection) by_raw.emplace_back(retrieval_distance(query, v), id);
  std::sort(by_raw.begin(), by_raw.end());
  std::vector<double> raw;
  std::vector<const std::vector<float>*> pool;
  for (const auto& [d, id] : by_raw) raw.push_back(d), pool.push_back(&collection.at(id));
  const std::vector<double> reranked =
      collection_reranked_distances(raw, pool, server::ServerOptions{}.retrieval.collection);
  std::vector<std::pair<double, std::string>> out;
  for (size_t x = 0; x < by_raw.size(); ++x) out.emplace_back(reranked[x], by_raw[x].second);
  std::sort(out.begin(), out.end());
  return out;
}

// Poses for the humanoid class: rest and three re-posings (bends of 20-60°, docs/design.md §1).
inline std::vector<HumanoidPose> test_poses() {
  return {HumanoidPose{},
          HumanoidPose{0.6, -0.4, 0.8, 0.5, 0.5, -0.3, 0.7, 0.2, 0.2},
          HumanoidPose{-0.3, 0.5, 0.3, 0.9, -0.4, 0.4, 0.3, 0.6, -0.2},
          HumanoidPose{0.4, 0.4, 0.6, 0.6, 0.3, 0.3, 0.5, 0.5, 0.0}};
}

// The generated retrieval set: `poses` humanoids (subdivision level 2, a chiral body: the left
// arm 1.3× the right, docs/design.md §1), their mirrors, two spheres (icosphere(3), one stretched) and
// two tori.
inline constexpr double kChiralLeftArm = 1.3;
inline std::vector<NamedMesh> generated_set(int poses = 4) {
  std::vector<NamedMesh> out;
  const std::vector<HumanoidPose> all = test_poses();
  for (int i = 0; i < poses; ++i) {
    const Humanoid h = humanoid({.subdivisions = 2, .pose = all[i], .left_arm_scale = kChiralLeftArm});
    out.push_back({"humanoid-" + std::to_string(i), "humanoid", h.mesh});
    out.push_back({"mirror-" + std::to_string(i), "mirror", mirrored(h).mesh});
  }
  out.push_back({"sphere-0", "sphere", icosphere(3)});
  Mesh ellipsoid = icosphere(3);
  ellipsoid.vertices.col(2) *= 1.6;
  out.push_back({"sphere-1", "sphere", ellipsoid});
  out.push_back({"torus-0", "torus", torus(48, 16, 1.0, 0.35)});
  out.push_back({"torus-1", "torus", torus(48, 16, 1.0, 0.5)});
  return out;
}

// Sends every shape of `shapes` through one IngestStream to `address` (a writer thread beside
// the reader, as a bulk ingestion job does) and returns every answer; `status` gets the stream's.
inline std::vector<v1::IngestStreamResponse> ingest_stream(const std::string& address,
                                                           const std::vector<NamedMesh>& shapes,
                                                           int seconds = 600, grpc::Status* status = nullptr) {
  auto stub = stub_for(address);
  auto ctx = context(seconds);
  auto stream = stub->IngestStream(ctx.get());
  std::thread writer([&] {
    for (const auto& s : shapes) {
      v1::IngestRequest r;
      r.set_id(s.id);
      *r.mutable_mesh() = mesh_message(s.mesh);
      if (!stream->Write(r)) break;
    }
    stream->WritesDone();
  });
  std::vector<v1::IngestStreamResponse> answers;
  v1::IngestStreamResponse a;
  while (stream->Read(&a)) answers.push_back(a);
  writer.join();
  const grpc::Status s = stream->Finish();
  if (status) *status = s;
  return answers;
}

// Ingests `shapes` through one IngestStream; every item must be stored.
inline void ingest_all(const std::string& address, const std::vector<NamedMesh>& shapes) {
  grpc::Status status;
  const auto answers = ingest_stream(address, shapes, 600, &status);
  for (const auto& a : answers) EXPECT_EQ(a.code(), 0) << a.id() << ": " << a.message();
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(answers.size(), shapes.size());
}

// `count` shapes for the scale-out tests, cycling through four classes: a chiral humanoid
// (subdivision 2) in pose i (bends of up to ±0.6 rad from sines of i), its mirror, an ellipsoid
// (icosphere(3) stretched 1 + 0.07 (i mod 20) along z) and a torus (tube radius
// 0.3 + 0.01 (i mod 40)), i = index / 4 (beyond 80 and 160 shapes the simple classes repeat).
inline std::vector<NamedMesh> mixed_set(int count) {
  std::vector<NamedMesh> out;
  for (int i = 0; i < count; ++i) {
    const int n = i / 4;
    const std::string suffix = std::to_string(n);
    switch (i % 4) {
      case 0:
      case 1: {
        auto bend = [&](int joint) { return 0.6 * std::sin(1.7 * n + 0.9 * joint + 0.3); };
        const HumanoidPose pose{bend(0), bend(1), bend(2), bend(3), bend(4), bend(5), bend(6), bend(7), 0.2 * bend(8)};
        const Humanoid h = humanoid({.subdivisions = 2, .pose = pose, .left_arm_scale = kChiralLeftArm});
        if (i % 4 == 0) out.push_back({"humanoid-" + suffix, "humanoid", h.mesh});
        else out.push_back({"mirror-" + suffix, "mirror", mirrored(h).mesh});
        break;
      }
      case 2: {
        Mesh ellipsoid = icosphere(3);
        ellipsoid.vertices.col(2) *= 1.0 + 0.07 * (n % 20);
        out.push_back({"sphere-" + suffix, "sphere", ellipsoid});
        break;
      }
      default: out.push_back({"torus-" + suffix, "torus", torus(48, 16, 1.0, 0.3 + 0.01 * (n % 40))});
    }
  }
  return out;
}

}  // namespace srd::test
