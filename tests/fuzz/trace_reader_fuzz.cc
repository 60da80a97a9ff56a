// Fuzz target: the ILC trace reader (clients/include/xins/client/ilc_trace.h) on arbitrary
// bytes. Checked: feeding in chunks parses the same as feeding all at once; a trace that reads
// writes text that reads back (strictly) to the same text.
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_check.h"
#include "xins/client/ilc_trace.h"

namespace {

absl::StatusOr<xins::client::Trace> Read(std::string_view in, bool strict, size_t chunk) {
  xins::client::ReadOptions options;
  options.strict = strict;
  xins::client::TraceReader reader(options);
  for (size_t i = 0; i < in.size(); i += chunk) reader.Feed(in.substr(i, chunk));
  return reader.Finish();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  const size_t chunk = size == 0 ? 1 : 1 + data[size - 1] % 97;
  for (bool strict : {true, false}) {
    auto whole = Read(in, strict, in.size() + 1);
    auto pieces = Read(in, strict, chunk);
    XINS_FUZZ_CHECK(whole.ok() == pieces.ok(), whole.status().ToString());
    if (!whole.ok()) {
      XINS_FUZZ_CHECK(!whole.status().message().empty(), "an error says what");
      continue;
    }
    const std::string text = xins::client::FormatTrace(*whole);
    XINS_FUZZ_CHECK(xins::client::FormatTrace(*pieces) == text, "chunked feed differs");
    auto again = Read(text, /*strict=*/true, text.size() + 1);
    XINS_FUZZ_CHECK(again.ok(), again.status().ToString());
    XINS_FUZZ_CHECK(xins::client::FormatTrace(*again) == text, "written trace reads back differently");
  }
  return 0;
}
