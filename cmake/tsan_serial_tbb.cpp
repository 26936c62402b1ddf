// Linked into every program of a ThreadSanitizer tree (SRD_SANITIZE=thread, core/CMakeLists.txt):
// TBB runs each parallel algorithm on the calling thread. Debian's libtbb is not instrumented, so
// TSan cannot see the happens-before of its task hand-off (spawn on one thread, execute on a worker,
// join on the first): every value a parallel_for body reads that its caller wrote came out as a
// race (1,700+ reports in the first full run, docs/hardening.md "TSan"). With one TBB thread the
// races TSan can still find are those between srd's own threads (gRPC handlers, the ingest
// workers, the store, the index, the viewer's HTTP threads), which is what the TSan run is for;
// races between iterations of one parallel_for are out of its reach (the ASan tree and the
// 1-against-2-threads matcher test check those bodies).
#include <tbb/global_control.h>

namespace {
const tbb::global_control serial_tbb(tbb::global_control::max_allowed_parallelism, 1);
}  // namespace
