#include "server/callback_service.hpp"

#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>

namespace srd::server {

void SrdCallbackService::log(const char* method, const std::string& id, const grpc::Status& status, double ms,
                             const std::string& extra) {
  stats_.record(method, status.ok(), ms);
  if (!service_.options().log_requests) return;
  std::fprintf(stderr, "srd-server: %s id=%s status=%s ms=%.2f%s%s\n", method, id.c_str(),
               status.ok() ? "OK" : status_code_name(status.error_code()), ms, extra.c_str(),
               status.ok() ? "" : (" error=\"" + status.error_message() + "\"").c_str());
}

grpc::ServerUnaryReactor* SrdCallbackService::Ingest(grpc::CallbackServerContext* ctx, const v1::IngestRequest* request,
                                                     v1::IngestResponse* response) {
  bool answered = false;
  const auto start = Clock::now();
  const grpc::Status pre = mapped_status([&] { answered = service_.ingest_precheck(*request, *response); });
  if (!pre.ok() || answered) {
    auto* reactor = UnaryReactor::make();
    log("Ingest", request->id(), pre, ms_since(start), answered ? " skipped" : "");
    reactor->finish(pre);
    return reactor;
  }
  return pooled(ctx, "Ingest", request->id(), [this, request, response] { service_.ingest(*request, *response); });
}

// Bulk ingestion: up to `stream_window` items computed at once; answers are written one at a
// time in completion order, each with its own status; no item is read while the window is full
// (back-pressure reaches the client through flow control).
class SrdCallbackService::IngestStreamReactor final
    : public grpc::ServerBidiReactor<v1::IngestRequest, v1::IngestStreamResponse> {
 public:
  explicit IngestStreamReactor(SrdCallbackService& owner) : owner_(owner), start_(Clock::now()) {
    {
      // The reactions run on other gRPC threads, ordered after this constructor inside libgrpc
      // (invisible to TSan, as in OnDone): releasing mutex_ here publishes the members to them.
      std::lock_guard lock(mutex_);
      reading_ = true;
    }
    StartRead(&incoming_);
  }

  void OnReadDone(bool ok) override {
    std::lock_guard lock(mutex_);
    reading_ = false;
    if (!ok) {
      read_done_ = true;
    } else {
      // incoming_ is gRPC's to parse the next request into, on its thread, before any srd code
      // runs there: taken out unrecorded (server/tsan_annotations.hpp).
      auto request = [this] {
        SrdTsanIgnoreScope ignore;
        auto taken = std::make_shared<v1::IngestRequest>(std::move(incoming_));
        incoming_.Clear();
        return taken;
      }();
      const uint64_t sequence = next_sequence_++;
      ++in_flight_;
      owner_.pool_.submit([this, request, sequence] { process(*request, sequence); });
    }
    run(next_actions());
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard lock(mutex_);
    writing_ = false;
    if (!ok) broken_ = true;  // the client is gone: the remaining answers are dropped
    run(next_actions());
  }

  void OnDone() override {
    // gRPC calls OnDone after every other reaction has returned, but orders them inside libgrpc,
    // where ThreadSanitizer cannot see it (docs/hardening.md, "TSan"): taking mutex_ makes the
    // order explicit, so the counters read here and the members destroyed below come after the
    // last item's critical section.
    std::string counts;
    {
      std::lock_guard lock(mutex_);
      counts = " items=" + std::to_string(next_sequence_) + " stored=" + std::to_string(stored_) +
               " skipped=" + std::to_string(skipped_) + " failed=" + std::to_string(failed_);
    }
    owner_.log("IngestStream", "", grpc::Status::OK, ms_since(start_), counts);
    delete this;
  }

 private:
  struct Actions {
    bool read = false, write = false, finish = false;
  };

  void process(const v1::IngestRequest& request, uint64_t sequence) {
    v1::IngestStreamResponse answer;
    answer.set_sequence(sequence);
    answer.set_id(request.id());
    const auto start = Clock::now();
    const grpc::Status status = mapped_status([&] { owner_.service_.ingest(request, *answer.mutable_result()); });
    answer.set_code(status.error_code());
    answer.set_message(status.error_message());
    if (!status.ok()) answer.clear_result();
    if (owner_.service_.options().log_requests)
      std::fprintf(stderr, "srd-server: IngestStream.item id=%s status=%s ms=%.2f\n", request.id().c_str(),
                   status_code_name(status.error_code()), ms_since(start));
    std::lock_guard lock(mutex_);
    --in_flight_;
    if (!status.ok()) ++failed_;
    else if (answer.result().skipped()) ++skipped_;
    else ++stored_;
    pending_.push_back(std::move(answer));
    run(next_actions());
  }

  // Under mutex_: what to start next, with the flags set before the lock is released.
  Actions next_actions() {
    Actions a;
    if (broken_) pending_.clear();
    if (!writing_ && !pending_.empty()) {
      writing_ = true;
      outgoing_ = std::move(pending_.front());
      pending_.pop_front();
      a.write = true;
    }
    const int held = in_flight_ + static_cast<int>(pending_.size()) + (writing_ ? 1 : 0);
    if (!reading_ && !read_done_ && held < owner_.service_.options().stream_window) {
      reading_ = true;
      a.read = true;
    }
    if (read_done_ && in_flight_ == 0 && pending_.empty() && !writing_ && !finished_) {
      finished_ = true;
      a.finish = true;
    }
    return a;
  }

  // Under mutex_ too: gRPC serialises outgoing_ inside StartWrite, and the next reaction (on
  // another thread, after its own lock) overwrites or destroys it; gRPC orders them inside libgrpc,
  // invisibly to TSan, and the lock makes that order visible. No reaction runs inside a Start* or
  // Finish call (gRPC schedules them), so holding the lock there cannot deadlock.
  void run(const Actions& a) {
    if (a.write) StartWrite(&outgoing_);
    if (a.read) StartRead(&incoming_);
    if (a.finish) Finish(grpc::Status::OK);
  }

  SrdCallbackService& owner_;
  const Clock::time_point start_;
  std::mutex mutex_;
  v1::IngestRequest incoming_;
  v1::IngestStreamResponse outgoing_;
  std::deque<v1::IngestStreamResponse> pending_;
  bool reading_ = false, read_done_ = false, writing_ = false, broken_ = false, finished_ = false;
  int in_flight_ = 0;
  uint64_t next_sequence_ = 0;
  int stored_ = 0, skipped_ = 0, failed_ = 0;
};

grpc::ServerBidiReactor<v1::IngestRequest, v1::IngestStreamResponse>* SrdCallbackService::IngestStream(
    grpc::CallbackServerContext*) {
  // Built unrecorded, like UnaryReactor (callback_service.hpp): gRPC's threads read it, and parse
  // into its incoming_, before any srd code runs on them.
  SrdTsanIgnoreScope ignore;
  return new IngestStreamReactor(*this);
}

}  // namespace srd::server
