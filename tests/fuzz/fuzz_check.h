// What the fuzz targets share: checks that abort (so libFuzzer, or the regression driver,
// reports the input) and the length-delimited protobuf framing gRPC streams are replayed in.
#ifndef XINS_TESTS_FUZZ_FUZZ_CHECK_H_
#define XINS_TESTS_FUZZ_FUZZ_CHECK_H_

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/util/delimited_message_util.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

#define XINS_FUZZ_CHECK(cond, what)                                                   \
  do {                                                                                \
    if (!(cond)) {                                                                    \
      std::fprintf(stderr, "%s:%d: check failed: %s: %s\n", __FILE__, __LINE__, #cond, \
                   std::string(what).c_str());                                        \
      std::abort();                                                                   \
    }                                                                                 \
  } while (0)

namespace xins::fuzz {

// The value, or abort saying what failed.
template <typename T>
T Must(absl::StatusOr<T> v, const std::string& what = "") {
  XINS_FUZZ_CHECK(v.ok(), what + (what.empty() ? "" : ": ") + v.status().ToString());
  return *std::move(v);
}

// The messages of a stream: each a varint length and that many bytes, as
// google::protobuf::util::SerializeDelimitedToOstream writes them. Stops at the first message
// that does not parse (the rest of a fuzzed input is noise) or after `max_messages`.
template <typename Message>
std::vector<Message> ParseDelimited(const uint8_t* data, size_t size, size_t max_messages) {
  std::vector<Message> out;
  google::protobuf::io::CodedInputStream in(data, static_cast<int>(size));
  while (out.size() < max_messages) {
    Message m;
    bool clean_eof = false;
    if (!google::protobuf::util::ParseDelimitedFromCodedStream(&m, &in, &clean_eof)) break;
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace xins::fuzz

#endif  // XINS_TESTS_FUZZ_FUZZ_CHECK_H_
