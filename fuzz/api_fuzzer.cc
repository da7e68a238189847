// libFuzzer target for neuroposed's API: each input is read as a script of calls
// (fuzz/api_script.h) that run against the daemon in this process (fuzz/api_driver.h); every
// answer is checked (fuzz/api_checks.h), and after each call the daemon must hold nothing (no
// stream, job or stack byte left behind).
#include <cstddef>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "fuzz/api_checks.h"
#include "fuzz/api_driver.h"
#include "fuzz/api_script.h"
#include "fuzz/fuzz_checks.h"

NEUROPOSE_FUZZ_TARGET(FuzzApi) {
  using namespace neuropose::fuzz;
  ServiceUnderFuzz& service = ServiceUnderFuzz::Get();
  for (const ApiCall& call : ApiScriptFromBytes({data, size})) {
    const CallRecord record = service.Run(call);
    CheckCall(call, record, service);
  }
  NEUROPOSE_FUZZ_CHECK(
      service.WaitUntilIdle(ServiceUnderFuzz::kHangSeconds),
      absl::StrCat("the daemon still holds work ", ServiceUnderFuzz::kHangSeconds,
                   " s after the script: ", service.daemon().open_streams(), " streams, ",
                   service.daemon().stack_memory().total_bytes(), " stack bytes, ",
                   service.daemon().frame_memory().total_bytes(), " frame bytes"));
  return 0;
}
