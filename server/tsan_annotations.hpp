#pragma once
// ThreadSanitizer annotations of the hand-offs srd makes through gRPC (docs/design.md §6.9). gRPC
// orders them inside libgrpc, which Debian builds without TSan, so TSan cannot see the order and
// reports srd's accesses before a hand-off against gRPC's after it. Each macro compiles to nothing
// outside a TSan build (clang's __has_feature(thread_sanitizer), gcc's __SANITIZE_THREAD__).
//
// - SRD_TSAN_RELEASE(p) right before srd hands something to gRPC (a reactor's Finish), and
//   SRD_TSAN_ACQUIRE(p) where gRPC hands control back on its own thread (OnDone, a completion
//   callback's first statement): what srd did before the release happens before what follows the
//   acquire. An access after the release (a write to a response after Finish) is still a race.
// - SrdTsanIgnoreScope: the thread's memory accesses are not recorded in the scope, for the objects
//   srd builds for gRPC to fill on its completion thread before any srd code runs there (a client
//   call's response message, parsed by libprotobuf): no acquire is possible on that side. Keep it
//   around the construction only.
// - ordered_completion(body): a client call's completion callback whose body is ordered after its
//   creation (each copy of the callable releases on its own address, the body acquires on it).
#if defined(__SANITIZE_THREAD__)
#define SRD_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define SRD_TSAN 1
#endif
#endif

#ifdef SRD_TSAN
#include <sanitizer/tsan_interface.h>
extern "C" void __tsan_ignore_thread_begin();
extern "C" void __tsan_ignore_thread_end();
#define SRD_TSAN_RELEASE(p) __tsan_release(const_cast<void*>(static_cast<const volatile void*>(p)))
#define SRD_TSAN_ACQUIRE(p) __tsan_acquire(const_cast<void*>(static_cast<const volatile void*>(p)))
#else
#define SRD_TSAN_RELEASE(p) ((void)0)
#define SRD_TSAN_ACQUIRE(p) ((void)0)
#endif

#include <functional>
#include <utility>

#include <grpcpp/support/status.h>

namespace srd::server {

class SrdTsanIgnoreScope {
 public:
#ifdef SRD_TSAN
  SrdTsanIgnoreScope() { __tsan_ignore_thread_begin(); }
  ~SrdTsanIgnoreScope() { __tsan_ignore_thread_end(); }
#else
  SrdTsanIgnoreScope() = default;
  ~SrdTsanIgnoreScope() {}  // user-provided: no unused-variable warning for a scope guard
#endif
  SrdTsanIgnoreScope(const SrdTsanIgnoreScope&) = delete;
  SrdTsanIgnoreScope& operator=(const SrdTsanIgnoreScope&) = delete;
};

// gRPC copies and moves the std::function into its own storage (CallbackUnaryCallImpl copies it)
// and runs it on a completion thread. Every copy of the callable releases on its own address when
// it is made, on the thread that makes it, and the body acquires on its own address first: so
// what that thread did before (its creator's work, gRPC's copy) happens before the body, and
// nothing of the callable is read before the acquire (the body's captures are read after it).
template <class Body>
std::function<void(grpc::Status)> ordered_completion(Body body) {
  struct Ordered {
    Body body;
    explicit Ordered(Body b) : body(std::move(b)) { SRD_TSAN_RELEASE(this); }
    Ordered(const Ordered& other) : body(other.body) { SRD_TSAN_RELEASE(this); }
    Ordered(Ordered&& other) noexcept : body(std::move(other.body)) { SRD_TSAN_RELEASE(this); }
    void operator()(grpc::Status status) {
      SRD_TSAN_ACQUIRE(this);
      body(std::move(status));
    }
  };
  return std::function<void(grpc::Status)>(Ordered(std::move(body)));
}

}  // namespace srd::server
