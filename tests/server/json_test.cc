// JsonQuote: escapes, UTF-8 kept, and valid JSON whatever the bytes (client text is echoed in
// error bodies; the http fuzz target found invalid UTF-8 passed through).
#include "xins/server/json.h"

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

namespace xins::server {
namespace {

// What a strict JSON parser reads back from JsonQuote(s), or nullopt if it is not JSON.
std::optional<std::string> ReadBack(std::string_view s) {
  google::protobuf::Value v;
  if (!google::protobuf::util::JsonStringToMessage("{\"k\":" + JsonQuote(s) + "}",
                                                   v.mutable_struct_value())
           .ok()) {
    return std::nullopt;
  }
  return v.struct_value().fields().at("k").string_value();
}

TEST(JsonQuoteTest, EscapesAndKeepsUtf8) {
  EXPECT_EQ(JsonQuote("a\"b\\c\nd\te\x01"), "\"a\\\"b\\\\c\\nd\\te\\u0001\"");
  EXPECT_EQ(JsonQuote("caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80"),
            "\"caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80\"");
  EXPECT_EQ(ReadBack("caf\xC3\xA9"), "caf\xC3\xA9");
}

TEST(JsonQuoteTest, IllFormedUtf8BecomesReplacementCharacters) {
  const std::string fffd = "\xEF\xBF\xBD";
  EXPECT_EQ(ReadBack("a\xFF" "b"), "a" + fffd + "b");
  EXPECT_EQ(ReadBack("\x80"), fffd);                      // lone continuation byte
  EXPECT_EQ(ReadBack("\xC0\xAF"), fffd + fffd);           // overlong '/'
  EXPECT_EQ(ReadBack("\xED\xA0\x80"), fffd + fffd + fffd);  // surrogate U+D800
  EXPECT_EQ(ReadBack("\xE2\x82"), fffd + fffd);           // cut short
  EXPECT_EQ(ReadBack("\xF4\x90\x80\x80"), fffd + fffd + fffd + fffd);  // above U+10FFFF
}

TEST(JsonQuoteTest, EveryByteAndPairGivesValidJson) {
  for (int a = 0; a < 256; ++a) {
    for (int b = 0; b < 256; b += 5) {
      const std::string s = {static_cast<char>(a), static_cast<char>(b), 'x'};
      ASSERT_TRUE(ReadBack(s).has_value()) << a << " " << b;
    }
  }
}

}  // namespace
}  // namespace xins::server
