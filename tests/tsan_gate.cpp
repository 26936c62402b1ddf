// The TSan tree's check of its own filter (built only with SRD_SANITIZE=thread, tests/CMakeLists.txt;
// docs/hardening.md "TSan"). `.ci/sanitize tsan` passes when no process writes a report, so what
// must be shown is that a race in srd code still writes one. Each test runs this program again as a
// child (--child=MODE), a gRPC callback server of srd.v1.Srd answering Stats through srd's
// UnaryReactor (server/callback_service.hpp) and a client calling it from two threads, under the
// options of .ci/sanitize (its suppressions, halt_on_error=1) with the reports written to a
// directory of the test's own, and reads what the child wrote:
//   clean              no race of srd's: no report, though gRPC's inline code ran on several threads;
//   clean, filter off  the same child reports gRPC's inline code against itself: the filter
//                      (cmake/tsan_report_filter.cpp) is what makes the first one clean;
//   handler-race       the handler writes a counter that a thread of the child writes too: reported,
//                      the handler's frame on top, gRPC's frames under it;
//   write-after-finish the work (on a thread of srd's, as the pool's) writes the response after
//                      finish(), and gRPC destroys it on its thread: reported (srd against gRPC);
//   pooled             the same work without the late write: no report (UnaryReactor's release
//                      and acquire order the work before gRPC's destruction of the messages).
//   handler-race with `race:grpc` added to the suppressions: not reported, which is why the filter
//                      is not a `race:` entry.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "server/callback_service.hpp"
#include "srd/v1/srd.grpc.pb.h"
#include "tests/server_processes.hpp"

// ---- the child -------------------------------------------------------------------------------

// Written by the handler and by a thread of the child's main, with nothing ordering them. Outside
// the anonymous namespace, so that the compiler keeps the stores to it.
long srd_tsan_gate_counter = 0;  // NOLINT: the deliberate race
__attribute__((noinline)) void srd_tsan_gate_handler_write(long value) { srd_tsan_gate_counter = value; }

namespace {

namespace fs = std::filesystem;
// A repeated field: gRPC's destruction of the response reads what this writes.
__attribute__((noinline)) void srd_tsan_gate_response_write_after_finish(srd::v1::StatsResponse* response) {
  response->add_methods();
}

class GateService final : public srd::v1::Srd::CallbackService {
 public:
  explicit GateService(std::string mode) : mode_(std::move(mode)) {}

  grpc::ServerUnaryReactor* Stats(grpc::CallbackServerContext*, const srd::v1::StatsRequest*,
                                  srd::v1::StatsResponse* response) override {
    auto* reactor = srd::server::UnaryReactor::make();
    if (mode_ == "pooled" || mode_ == "write-after-finish") {
      // On a thread of srd's, as the FeaturePool's work: never the gRPC thread that completes the call.
      std::thread([reactor, response, late = mode_ == "write-after-finish"] {
        response->set_ingest_in_flight(1);
        reactor->finish(grpc::Status::OK);
        if (late) srd_tsan_gate_response_write_after_finish(response);
      }).detach();
      return reactor;
    }
    if (mode_ == "handler-race") srd_tsan_gate_handler_write(1);
    response->set_ingest_in_flight(1);
    reactor->finish(grpc::Status::OK);
    return reactor;
  }

 private:
  std::string mode_;
};

int run_child(const std::string& mode) {
  std::atomic<bool> stop{false};
  std::thread racer;
  if (mode == "handler-race")
    racer = std::thread([&] {
      for (long i = 0; !stop.load(std::memory_order_relaxed); ++i) {
        srd_tsan_gate_handler_write(i);
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
    });
  GateService service(mode);
  int port = 0;
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) return 3;
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials());
  int failures = 0;
  std::vector<std::thread> clients;
  std::atomic<int> failed{0};
  for (int t = 0; t < 2; ++t)
    clients.emplace_back([&] {
      auto stub = srd::v1::Srd::NewStub(channel);
      for (int k = 0; k < 30; ++k) {
        grpc::ClientContext context;
        srd::v1::StatsResponse response;
        if (!stub->Stats(&context, srd::v1::StatsRequest(), &response).ok() || response.ingest_in_flight() != 1)
          failed.fetch_add(1);
      }
    });
  for (std::thread& c : clients) c.join();
  failures = failed.load();
  stop = true;
  if (racer.joinable()) racer.join();
  server->Shutdown();
  return failures == 0 ? 0 : 4;
}

// ---- the tests -------------------------------------------------------------------------------

struct ChildRun {
  int exit_code = -1;
  std::string reports;  // every report file, concatenated
  int files = 0;
};

ChildRun run(const std::string& mode, const std::string& environment = "", const std::string& extra_suppression = "") {
  const fs::path dir = fs::temp_directory_path() / ("srd-tsan-gate-" + std::to_string(getpid()) + "-" + mode);
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string suppressions = SRD_TSAN_SUPPRESSIONS;
  if (!extra_suppression.empty()) {
    std::ifstream in(suppressions);
    std::ostringstream text;
    text << in.rdbuf() << "\n" << extra_suppression << "\n";
    suppressions = (dir / "extra.supp").string();
    std::ofstream(suppressions) << text.str();
  }
  const std::string options = "suppressions=" + suppressions +
                              ":ignore_noninstrumented_modules=1:halt_on_error=1:log_path=" + (dir / "tsan").string();
  const srd::test::CliRun r = srd::test::run_command("TSAN_OPTIONS='" + options + "' SRD_TSAN_FILTER_LOG= " + environment +
                                                     " " + SRD_BINARY_DIR + "/tests/tsan_gate_test --child=" + mode);
  ChildRun out;
  out.exit_code = r.exit_code;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().filename().string().rfind("tsan.", 0) != 0) continue;
    std::ifstream in(entry.path());
    std::ostringstream text;
    text << in.rdbuf();
    out.reports += text.str();
    ++out.files;
  }
  fs::remove_all(dir);
  return out;
}

// TSan's exit code for a process that stopped on a report (halt_on_error=1).
constexpr int kTsanExit = 66;

TEST(TsanGate, AServerWithoutAnSrdRaceWritesNoReport) {
  const ChildRun r = run("clean");
  EXPECT_EQ(r.exit_code, 0) << r.reports.substr(0, 4000);
  EXPECT_EQ(r.files, 0) << r.reports.substr(0, 4000);
}

TEST(TsanGate, WorkOnAnSrdThreadFinishedThroughUnaryReactorWritesNoReport) {
  const ChildRun r = run("pooled");
  EXPECT_EQ(r.exit_code, 0) << r.reports.substr(0, 4000);
  EXPECT_EQ(r.files, 0) << r.reports.substr(0, 4000);
}

TEST(TsanGate, WithoutTheFilterTheSameServerReportsGrpcAgainstItself) {
  // Whether two gRPC threads run the same call's inline code is timing: in about 1 run of 5 the
  // 60 calls have none (run 7), so up to 5 children, the first that reports is read.
  ChildRun r;
  for (int attempt = 0; attempt < 5 && r.files == 0; ++attempt) r = run("clean", "SRD_TSAN_FILTER=off");
  EXPECT_EQ(r.exit_code, kTsanExit);
  ASSERT_EQ(r.files, 1);
  EXPECT_NE(r.reports.find("WARNING: ThreadSanitizer: data race"), std::string::npos) << r.reports.substr(0, 4000);
  EXPECT_NE(r.reports.find("/usr/include/grpcpp/"), std::string::npos) << r.reports.substr(0, 4000);
}

TEST(TsanGate, ARaceInAHandlerIsReported) {
  const ChildRun r = run("handler-race");
  EXPECT_EQ(r.exit_code, kTsanExit);
  ASSERT_EQ(r.files, 1);
  EXPECT_NE(r.reports.find("WARNING: ThreadSanitizer: data race"), std::string::npos) << r.reports.substr(0, 4000);
  // On top of both accesses, with gRPC's handler machinery under the handler's.
  EXPECT_NE(r.reports.find("#0 srd_tsan_gate_handler_write"), std::string::npos) << r.reports.substr(0, 4000);
  EXPECT_NE(r.reports.find("GateService::Stats"), std::string::npos) << r.reports.substr(0, 4000);
  EXPECT_NE(r.reports.find("grpc::internal::CallbackUnaryHandler"), std::string::npos) << r.reports.substr(0, 4000);
}

TEST(TsanGate, AWriteToTheResponseAfterFinishIsReported) {
  const ChildRun r = run("write-after-finish");
  EXPECT_EQ(r.exit_code, kTsanExit);
  ASSERT_EQ(r.files, 1);
  EXPECT_NE(r.reports.find("WARNING: ThreadSanitizer:"), std::string::npos) << r.reports.substr(0, 4000);
  EXPECT_NE(r.reports.find("srd_tsan_gate_response_write_after_finish"), std::string::npos)
      << r.reports.substr(0, 4000);
}

TEST(TsanGate, ARaceGrpcSuppressionWouldHideTheHandlersRace) {
  const ChildRun r = run("handler-race", "", "race:grpc");
  EXPECT_EQ(r.exit_code, 0) << r.reports.substr(0, 4000);
  EXPECT_EQ(r.files, 0) << r.reports.substr(0, 4000);
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--child=", 0) == 0) return run_child(arg.substr(8));
  }
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
