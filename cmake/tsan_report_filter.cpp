// Linked into every program of a ThreadSanitizer tree (SRD_SANITIZE=thread, core/CMakeLists.txt),
// beside tsan_serial_tbb.cpp: the one filter of TSan's data-race reports that .ci/tsan.supp cannot
// express (docs/hardening.md "TSan", docs/design.md §6.9).
//
// Debian's gRPC, protobuf and abseil are not built with -fsanitize=thread, but their headers' inline
// code (gRPC's callback API, CallOpSet, protobuf's containers) is compiled into srd and instrumented.
// Its threads synchronise inside the uninstrumented libraries, so two pieces of that inline code on
// two gRPC threads look unordered to TSan: 1,335 of the 1,536 reports of run 4 (docs/hardening.md).
// A suppression file cannot single them out: `race:` matches any frame of either access stack and
// of the threads' creation stacks (`race:grpc` would hide every race in a handler gRPC calls, and
// tests/tsan_gate.cpp shows it does), and `race_top:` sees only the innermost frame and drops a
// report when EITHER access matches: on run 4, race_top on gRPC's, protobuf's and abseil's files
// drops 950 of the 1,335 (the others have libstdc++ on top: std::function, std::string, std::atomic
// inlined into gRPC's code) and 115 of the 201 reports with srd code on one side.
//
// So this file overrides TSan's report hook (__tsan::OnReport, a weak function the runtime calls for
// every report before printing it; TSan's own tests override it the same way) with this rule: a data
// race is dropped only when, on BOTH accesses, the racing code is gRPC's or abseil's. The racing
// code of an access is its first frame past libstdc++ (headers under .../include/c++/ and its
// .so), the protoc-generated messages (.../proto/gen/), protobuf's headers (their caller decides:
// srd's code setting a field, or gRPC's parsing, serialising and destroying a message) and TSan's
// own interceptors (frames of the program without a source); it is a library's when its source is
// under /usr/include/{grpcpp,grpc,grpc++,absl}/, or it has no source and lies in a shared library
// (Debian's libgrpc, libprotobuf, libabsl; srd links no .so of its own).
// Any report with srd code on one side is printed, and so is every other report type
// (use-after-free, mutex misuse, signal-unsafe calls, thread leaks): a hand-off between srd and gRPC
// is annotated where srd makes it (server/tsan_annotations.hpp), not filtered.
//
// With SRD_TSAN_FILTER_LOG=DIR each dropped report appends one line to DIR/filtered.PID (its two
// racing frames), which is how docs/hardening.md counts them; SRD_TSAN_FILTER=off turns the filter
// off (tests/tsan_gate.cpp checks both ways). Nothing here is instrumented (no_sanitize) and nothing
// allocates: the hook runs inside TSan's report, with its locks held.
#include <fcntl.h>
#include <sanitizer/common_interface_defs.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>

extern "C" {
// tsan_debugging.cpp (compiler-rt 14), exported by the runtime for debuggers and report hooks.
int __tsan_get_report_data(void* report, const char** description, int* count, int* stack_count, int* mop_count,
                           int* loc_count, int* mutex_count, int* thread_count, int* unique_tid_count,
                           void** sleep_trace, uintptr_t trace_size);
int __tsan_get_report_mop(void* report, uintptr_t idx, int* tid, void** addr, int* size, int* write, int* atomic,
                          void** trace, uintptr_t trace_size);
}

namespace __tsan {
struct ReportDesc;
bool OnReport(const ReportDesc* rep, bool suppressed);
}  // namespace __tsan

#if defined(__has_attribute) && __has_attribute(disable_sanitizer_instrumentation)
#define SRD_NO_TSAN __attribute__((disable_sanitizer_instrumentation, noinline))
#else
#define SRD_NO_TSAN __attribute__((no_sanitize("thread"), noinline))
#endif

namespace {

constexpr int kMaxFrames = 128;
constexpr int kSymbolBuffer = 8192;

SRD_NO_TSAN bool starts_with(const char* s, const char* prefix) {
  for (; *prefix; ++s, ++prefix)
    if (*s != *prefix) return false;
  return true;
}

SRD_NO_TSAN bool contains(const char* s, const char* part) {
  for (; *s; ++s)
    if (starts_with(s, part)) return true;
  return false;
}

SRD_NO_TSAN std::size_t length(const char* s) {
  std::size_t n = 0;
  while (s[n]) ++n;
  return n;
}

SRD_NO_TSAN bool equals(const char* a, const char* b) { return starts_with(a, b) && a[length(b)] == 0; }

// One symbolised frame: "function\x1f" "file\x1f" "module", TSan's "<null>" for what it does not know.
struct Frame {
  const char* function;
  const char* file;
  const char* module;
};

SRD_NO_TSAN bool split(char* text, Frame& frame) {
  frame.function = text;
  char* p = text;
  while (*p && *p != '\x1f') ++p;
  if (!*p) return false;
  *p++ = 0;
  frame.file = p;
  while (*p && *p != '\x1f') ++p;
  if (!*p) return false;
  *p++ = 0;
  frame.module = p;
  return true;
}

SRD_NO_TSAN bool unknown(const char* s) { return *s == 0 || equals(s, "<null>"); }

SRD_NO_TSAN bool in_shared_library(const Frame& f) { return contains(f.module, ".so"); }

// The C and C++ runtimes' own .so files (a thread's start, an exception's unwinding).
SRD_NO_TSAN bool in_runtime_library(const Frame& f) {
  return contains(f.module, "libstdc++.so") || contains(f.module, "libc.so") || contains(f.module, "libm.so") ||
         contains(f.module, "libgcc_s.so");
}

// libstdc++, protoc's output, protobuf's inline code (a repeated field's Add, an arena string's
// Set: srd's when srd calls them, gRPC's when it parses or destroys) and TSan's interceptors: the
// caller decides whose access it is. By
// file, not by name: a template's name begins with its return type ("std::vector<...> srd::...").
SRD_NO_TSAN bool transparent(const Frame& f) {
  if (contains(f.file, "/include/c++/") || contains(f.file, "/proto/gen/") ||
      starts_with(f.file, "/usr/include/google/protobuf/"))
    return true;
  return unknown(f.file) && (!in_shared_library(f) || in_runtime_library(f));
}

SRD_NO_TSAN bool library(const Frame& f) {
  static const char* const kHeaders[] = {"/usr/include/grpcpp/", "/usr/include/grpc/", "/usr/include/grpc++/",
                                         "/usr/include/absl/"};
  for (const char* h : kHeaders)
    if (starts_with(f.file, h)) return true;
  return unknown(f.file) && in_shared_library(f);
}

char g_symbols[kSymbolBuffer];
char g_racing[2][512];

SRD_NO_TSAN void copy(char* out, std::size_t n, const char* a, const char* sep, const char* b) {
  const char* parts[3] = {a, sep, b};
  std::size_t i = 0;
  for (const char* s : parts)
    for (; *s && i + 1 < n; ++s) out[i++] = *s;
  out[i] = 0;
}

// Whether the racing code of access `mop` is a library's; its frame goes to g_racing[mop].
SRD_NO_TSAN bool racing_code_is_library(void* report, int mop) {
  void* trace[kMaxFrames] = {};
  int tid = 0, size = 0, write = 0, atomic = 0;
  void* addr = nullptr;
  __tsan_get_report_mop(report, mop, &tid, &addr, &size, &write, &atomic, trace, kMaxFrames);
  copy(g_racing[mop], sizeof g_racing[mop], "(every frame transparent)", "", "");
  for (int i = 0; i < kMaxFrames && trace[i]; ++i) {
    if (i > 0 && trace[i] == trace[i - 1]) continue;  // the inlined frames of one pc: symbolised below
    g_symbols[0] = 0;
    // Every frame inlined at this pc, innermost first, NUL-separated.
    __sanitizer_symbolize_pc(trace[i], "%f\x1f%s\x1f%m", g_symbols, sizeof g_symbols);
    for (char* s = g_symbols; *s && s < g_symbols + sizeof g_symbols;) {
      char* next = s;
      while (*next) ++next;
      Frame f{};
      if (split(s, f) && !transparent(f)) {
        copy(g_racing[mop], sizeof g_racing[mop], f.function, " @ ", unknown(f.file) ? f.module : f.file);
        return library(f);
      }
      s = next + 1;
    }
  }
  return false;  // nothing but libstdc++ and generated code: reported
}

SRD_NO_TSAN void log_filtered() {
  static int fd = -2;
  if (fd == -2) {
    fd = -1;
    const char* dir = std::getenv("SRD_TSAN_FILTER_LOG");
    if (dir && *dir) {
      char path[1024], pid[24];
      long p = static_cast<long>(getpid());
      int n = 0;
      char digits[24];
      do digits[n++] = static_cast<char>('0' + p % 10), p /= 10;
      while (p > 0);
      for (int i = 0; i < n; ++i) pid[i] = digits[n - 1 - i];
      pid[n] = 0;
      copy(path, sizeof path, dir, "/filtered.", pid);
      fd = static_cast<int>(syscall(SYS_openat, AT_FDCWD, path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644));
    }
  }
  if (fd < 0) return;
  char line[1100];
  copy(line, sizeof line, g_racing[0], " || ", g_racing[1]);
  std::size_t n = length(line);
  line[n] = '\n';
  syscall(SYS_write, fd, line, n + 1);
}

}  // namespace

namespace __tsan {

SRD_NO_TSAN bool OnReport(const ReportDesc* rep, bool suppressed) {
  if (suppressed) return true;  // .ci/tsan.supp matched
  static int enabled = -1;
  if (enabled < 0) {
    const char* v = std::getenv("SRD_TSAN_FILTER");
    enabled = !(v && equals(v, "off"));
  }
  if (!enabled) return false;
  void* report = const_cast<ReportDesc*>(rep);
  const char* description = "";
  int count = 0, stacks = 0, mops = 0, locs = 0, mutexes = 0, threads = 0, tids = 0;
  void* sleep[1] = {};
  __tsan_get_report_data(report, &description, &count, &stacks, &mops, &locs, &mutexes, &threads, &tids, sleep, 1);
  if (!(equals(description, "data-race") || equals(description, "data-race-vptr")) || mops < 1 || mops > 2)
    return false;
  for (int i = 0; i < mops; ++i)
    if (!racing_code_is_library(report, i)) return false;
  if (mops == 1) copy(g_racing[1], sizeof g_racing[1], "(one access)", "", "");
  log_filtered();
  return true;
}

}  // namespace __tsan
