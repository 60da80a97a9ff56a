// The seal of a session checkpoint (checkpoints.h): an HMAC over the session id and the
// payload, under the fleet's key. Any change, another key, or another session's id is refused.
#include "xins/server/checkpoints.h"

#include <gtest/gtest.h>

namespace xins::server {
namespace {

const std::string kKey = "0123456789abcdef0123456789abcdef";

TEST(CheckpointSeal, RoundTrips) {
  const std::string sealed = Checkpoints::Seal(kKey, "s1", std::string("pay\0load", 8));
  ASSERT_EQ(sealed.substr(0, 4), "XCP1");
  auto payload = Checkpoints::Unseal(kKey, "s1", sealed);
  ASSERT_TRUE(payload.ok()) << payload.status();
  EXPECT_EQ(*payload, std::string("pay\0load", 8));
}

TEST(CheckpointSeal, RefusesEveryChangedByte) {
  const std::string sealed = Checkpoints::Seal(kKey, "s1", "the engine state");
  for (size_t i = 0; i < sealed.size(); ++i) {
    std::string changed = sealed;
    changed[i] ^= 0x20;
    auto payload = Checkpoints::Unseal(kKey, "s1", changed);
    EXPECT_EQ(payload.status().code(), absl::StatusCode::kPermissionDenied) << "byte " << i;
  }
}

TEST(CheckpointSeal, RefusesAnotherKeyOrSessionOrTruncation) {
  const std::string sealed = Checkpoints::Seal(kKey, "s1", "the engine state");
  auto other_key = Checkpoints::Unseal("another key of at least 16 bytes", "s1", sealed);
  EXPECT_EQ(other_key.status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_NE(other_key.status().message().find("HMAC"), std::string::npos);
  // A checkpoint copied under another session's id.
  EXPECT_FALSE(Checkpoints::Unseal(kKey, "s2", sealed).ok());
  for (size_t n : {size_t{0}, size_t{3}, size_t{20}, sealed.size() - 1}) {
    EXPECT_FALSE(Checkpoints::Unseal(kKey, "s1", sealed.substr(0, n)).ok()) << n;
  }
}

}  // namespace
}  // namespace xins::server
