// The srd client against an in-process srd-server: ingest of a folder (recursive, with a bad
// file), resumed ingest, health, match, retrieve, list, get, delete and their exit codes.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "server/server.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"

namespace srd {
namespace {

using test::CliRun;
using test::srd_cli;

// The stages of ClientCli.IngestsAFolderResumablyAndQueries, each on the folder and server it made.
struct CliFolder {
  std::filesystem::path meshes;
  std::string addr;  // " --server host:port"
  std::string file(const char* relative) const { return (meshes / relative).string(); }
};

// Five files (one broken, one not a mesh) in a nested folder; ingested twice, the second resumed.
void ingest_folder(const CliFolder& f) {
  const std::filesystem::path& meshes = f.meshes;
  const std::string& addr = f.addr;
  std::filesystem::create_directories(meshes / "nested");
  write_ply((meshes / "rest.ply").string(), humanoid({.subdivisions = 2, .pose = {}}).mesh);
  write_ply((meshes / "nested" / "posed.ply").string(),
            humanoid({.subdivisions = 2, .pose = test::test_poses()[1]}).mesh);
  write_ply((meshes / "nested" / "posed2.ply").string(),
            humanoid({.subdivisions = 2, .pose = test::test_poses()[2]}).mesh);
  write_ply((meshes / "nested" / "sphere.ply").string(), icosphere(3));
  std::ofstream((meshes / "broken.off").string()) << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
  std::ofstream((meshes / "notes.txt").string()) << "not a mesh\n";

  CliRun first = srd_cli("ingest " + meshes.string() + addr + " --json");
  EXPECT_EQ(first.exit_code, 3);  // one shape failed: bad input
  nlohmann::json j = nlohmann::json::parse(first.out);
  EXPECT_EQ(j["files"], 5);
  EXPECT_EQ(j["stored"], 4);
  EXPECT_EQ(j["skipped"], 0);
  ASSERT_EQ(j["failed"].size(), 1u);
  EXPECT_EQ(j["failed"][0]["id"], "broken");
  EXPECT_EQ(j["failed"][0]["code"], "INVALID_ARGUMENT");

  CliRun second = srd_cli("ingest " + meshes.string() + addr + " --json");  // resumed: nothing recomputed
  j = nlohmann::json::parse(second.out);
  EXPECT_EQ(j["stored"], 0);
  EXPECT_EQ(j["skipped"], 4);

  CliRun health = srd_cli("health" + addr);
  EXPECT_EQ(health.exit_code, 0);
  EXPECT_NE(health.out.find("SERVING"), std::string::npos);
}

// Match of stored ids: the matcher's options travel, feature options are refused; consensus
// through a stored shape equals the offline one of the files, with one key set.
void match_stored(const CliFolder& f) {
  const std::string& addr = f.addr;
  CliRun match = srd_cli("match rest posed" + addr);
  ASSERT_EQ(match.exit_code, 0);
  const nlohmann::json j = nlohmann::json::parse(match.out);
  EXPECT_GE(j["extreme"].size(), 4u);
  EXPECT_TRUE(j["srd_decided"].get<bool>());
  // The matcher's options travel with the request; feature options cannot (the server's apply).
  CliRun l1 = srd_cli("match rest posed --metric l1" + addr);
  ASSERT_EQ(l1.exit_code, 0);
  EXPECT_GT(std::abs(nlohmann::json::parse(l1.out)["cost"].get<double>() - j["cost"].get<double>()), 1e-3);
  EXPECT_EQ(srd_cli("match rest posed --bins 8" + addr).exit_code, 3);
  EXPECT_EQ(srd_cli("match rest posed --binning hard" + addr).exit_code, 3);
  EXPECT_EQ(srd_cli("match rest posed --binning medium" + addr).exit_code, 2);  // not a binning: usage
  // So does the limbs' frame (docs/design.md §4.7): read by default on these two 5-extreme bodies,
  // not read when off, and a side fraction outside [0, 1) is refused by the server.
  EXPECT_TRUE(j["limb_frame"].is_number()) << j["limb_frame"];
  EXPECT_FALSE(j["limb_frame_replaced"].get<bool>());
  CliRun frame_off = srd_cli("match rest posed --limb-frame-side 0" + addr);
  ASSERT_EQ(frame_off.exit_code, 0);
  EXPECT_TRUE(nlohmann::json::parse(frame_off.out)["limb_frame"].is_null());
  CliRun frame_bad = srd_cli("match rest posed --limb-frame-side 1.5" + addr);
  EXPECT_EQ(frame_bad.exit_code, 3);
  EXPECT_NE(frame_bad.err.find("limb_frame_side"), std::string::npos) << frame_bad.err;
  // JSON is the match's only output: --json is accepted and changes nothing but the timings.
  CliRun json_flag = srd_cli("match rest posed --json" + addr);
  ASSERT_EQ(json_flag.exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(json_flag.out)["sparse"], j["sparse"]);
  // Collection consensus through stored shapes: the humanoids' assignments all agree, so the
  // direct one stands with the support of both candidates' five tips.
  CliRun through = srd_cli("match rest posed --method partial --through posed2" + addr);
  ASSERT_EQ(through.exit_code, 0);
  nlohmann::json c = nlohmann::json::parse(through.out)["consensus"];
  EXPECT_TRUE(c["through"].is_null());
  EXPECT_EQ(c["direct_support"], 10);
  EXPECT_EQ(c["support"], 10);
  EXPECT_EQ(srd_cli("match rest posed --through rest" + addr).exit_code, 3);  // the source itself
  // The same offline, on the files.
  CliRun offline = srd_cli("match " + f.file("rest.ply") + " " + f.file("nested/posed.ply") + " --method partial --through " +
                           f.file("nested/posed2.ply"));
  ASSERT_EQ(offline.exit_code, 0);
  const nlohmann::json offline_json = nlohmann::json::parse(offline.out);
  EXPECT_EQ(offline_json["consensus"], c);
  // One writer, one key set, offline and from the server.
  auto keys = [](const nlohmann::json& object) {
    std::set<std::string> out;
    for (const auto& [key, value] : object.items()) out.insert(key);
    return out;
  };
  EXPECT_EQ(keys(offline_json), keys(nlohmann::json::parse(through.out)));
  EXPECT_EQ(offline_json["method"], "partial");
  EXPECT_TRUE(nlohmann::json::parse(through.out)["signs"].is_null());  // not in a MatchResponse
}

// A dense map from the server (its distances recomputed from the stored mesh, store schema 4) is
// the offline one of the same files, vertex for vertex; twice: the second from the cache.
void dense_match_equals_offline(const CliFolder& f) {
  CliRun dense_offline = srd_cli("match " + f.file("rest.ply") + " " + f.file("nested/posed.ply") + " --dense");
  ASSERT_EQ(dense_offline.exit_code, 0);
  const nlohmann::json dense_want = nlohmann::json::parse(dense_offline.out);
  ASSERT_EQ(dense_want["dense"].size(), humanoid({.subdivisions = 2, .pose = {}}).mesh.num_vertices());
  for (int round = 0; round < 2; ++round) {
    CliRun dense_served = srd_cli("match rest posed --dense" + f.addr);
    ASSERT_EQ(dense_served.exit_code, 0);
    const nlohmann::json dense_got = nlohmann::json::parse(dense_served.out);
    for (const char* key : {"dense", "sparse", "extreme", "cost", "distortion", "orientation_consistency", "mirrored",
                            "limb_frame", "limb_frame_replaced"})
      EXPECT_EQ(dense_got[key], dense_want[key]) << key << ", round " << round;
  }
}

// Retrieve, list, delete, and the exit codes of a missing id, a bad k and no server.
void retrieve_list_delete(const CliFolder& f) {
  const std::string& addr = f.addr;
  CliRun retrieve = srd_cli("retrieve rest -k 2 --chirality any --json" + addr);
  ASSERT_EQ(retrieve.exit_code, 0);
  const nlohmann::json j = nlohmann::json::parse(retrieve.out);
  ASSERT_EQ(j["hits"].size(), 2u);
  // The two poses before the sphere.
  EXPECT_EQ((std::set<std::string>{j["hits"][0]["id"], j["hits"][1]["id"]}), (std::set<std::string>{"posed", "posed2"}));

  CliRun list = srd_cli("list --json --page-size 2" + addr);
  ASSERT_EQ(list.exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(list.out).size(), 4u);

  EXPECT_EQ(srd_cli("delete rest" + addr).exit_code, 0);
  EXPECT_EQ(srd_cli("get rest" + addr).exit_code, 3);  // NOT_FOUND: bad input
  EXPECT_EQ(srd_cli("retrieve posed -k 0" + addr).exit_code, 3);
  EXPECT_EQ(srd_cli("health --server 127.0.0.1:1 --timeout 2").exit_code, 1);  // nobody there
}

TEST(ClientCli, IngestsAFolderResumablyAndQueries) {
  test::TempDir dir;
  server::Server server(test::quiet_options(dir.sub("db")));
  const CliFolder folder{dir.sub("meshes"), " --server " + server.address()};
  ASSERT_NO_FATAL_FAILURE(ingest_folder(folder));
  ASSERT_NO_FATAL_FAILURE(match_stored(folder));
  ASSERT_NO_FATAL_FAILURE(dense_match_equals_offline(folder));
  ASSERT_NO_FATAL_FAILURE(retrieve_list_delete(folder));
}

}  // namespace
}  // namespace srd

namespace srd {
namespace {

// The subcommand names a --help lists under "Subcommands:" (CLI11's layout: two spaces, the name,
// spaces, the description), so that a command added later cannot be left without examples.
std::vector<std::string> listed_subcommands(const std::string& help) {
  std::vector<std::string> names;
  const size_t at = help.find("\nSubcommands:\n");
  if (at == std::string::npos) return names;
  std::istringstream lines(help.substr(at + 14));
  for (std::string line; std::getline(lines, line) && line.rfind("  ", 0) == 0;)
    names.push_back(line.substr(2, line.find(' ', 2) - 2));
  return names;
}

// Every command's --help ends with examples (client/examples.cpp), the top level's too; the
// commands are those the helps list, walked from `srd --help` down.
TEST(ClientCli, EveryCommandsHelpEndsWithExamples) {
  std::vector<std::string> commands = {""};
  for (size_t i = 0; i < commands.size(); ++i) {
    const std::string command = commands[i];  // a copy: push_back below may reallocate `commands`
    const test::CliRun run = test::srd_cli(command + " --help");
    for (const std::string& sub : listed_subcommands(run.out)) commands.push_back(command.empty() ? sub : command + " " + sub);
    EXPECT_EQ(run.exit_code, 0) << command;
    const size_t at = run.out.rfind("\nExamples:\n");
    ASSERT_NE(at, std::string::npos) << "srd " << command << " --help has no examples";
    EXPECT_NE(run.out.find("  srd ", at), std::string::npos) << command;
  }
  // The walk found the commands (the listing's format is what it parses): the top level's 16 and
  // eval's 6 at least.
  EXPECT_GE(commands.size(), 23u);
  EXPECT_NE(std::find(commands.begin(), commands.end(), "eval loco"), commands.end());
}

}  // namespace
}  // namespace srd
