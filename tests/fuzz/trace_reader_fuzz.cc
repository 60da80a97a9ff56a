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

// Where two texts first differ, with the lines there, for the failure message.
std::string FirstDifference(const std::string& a, const std::string& b) {
  size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  const size_t from = a.rfind('\n', i == 0 ? 0 : i - 1);
  const size_t start = from == std::string::npos ? 0 : from + 1;
  auto line = [&](const std::string& s) { return s.substr(start, s.find('\n', start) - start); };
  return "at byte " + std::to_string(i) + ":\n  first:  " + line(a) + "\n  second: " + line(b);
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
    const std::string chunked = xins::client::FormatTrace(*pieces);
    XINS_FUZZ_CHECK(chunked == text, "chunked feed differs " + FirstDifference(text, chunked));
    auto again = Read(text, /*strict=*/true, text.size() + 1);
    XINS_FUZZ_CHECK(again.ok(), again.status().ToString());
    const std::string reread = xins::client::FormatTrace(*again);
    XINS_FUZZ_CHECK(reread == text, "written trace reads back differently " +
                                        FirstDifference(text, reread));
  }
  return 0;
}
