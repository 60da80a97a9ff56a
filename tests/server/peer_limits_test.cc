#include "xins/server/peer_limits.h"

#include <gtest/gtest.h>

#include "xins/server/metrics.h"

namespace xins::server {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using Clock = PeerLimits::Clock;

std::vector<Cidr> Trusted(std::initializer_list<const char*> blocks) {
  std::vector<Cidr> out;
  for (const char* b : blocks) {
    auto c = Cidr::Parse(b);
    EXPECT_TRUE(c.ok()) << b;
    out.push_back(*c);
  }
  return out;
}

TEST(CidrTest, ParsesAndContains) {
  auto net = Cidr::Parse("10.1.0.0/16");
  ASSERT_TRUE(net.ok());
  EXPECT_TRUE(net->Contains("10.1.200.3"));
  EXPECT_FALSE(net->Contains("10.2.0.1"));
  EXPECT_FALSE(net->Contains("::1"));
  EXPECT_FALSE(net->Contains("not an address"));
  auto one = Cidr::Parse("127.0.0.1");
  ASSERT_TRUE(one.ok());
  EXPECT_TRUE(one->Contains("127.0.0.1"));
  EXPECT_FALSE(one->Contains("127.0.0.2"));
  auto v6 = Cidr::Parse("2001:db8::/32");
  ASSERT_TRUE(v6.ok());
  EXPECT_TRUE(v6->Contains("2001:db8:ffff::1"));
  EXPECT_FALSE(v6->Contains("2001:db9::1"));
  for (const char* bad : {"", "10.0.0.0/33", "::/129", "10.0.0.0/x", "example.com/8"}) {
    EXPECT_EQ(Cidr::Parse(bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

TEST(ClientAddressTest, ForwardedForOnlyFromATrustedProxy) {
  const auto trusted = Trusted({"127.0.0.1", "10.0.0.0/8"});
  // Untrusted peer: its header is ignored, whatever it says.
  EXPECT_EQ(ClientAddress("192.0.2.7", "198.51.100.1", trusted), "192.0.2.7");
  // Trusted peer: the last hop (the address the proxy itself saw).
  EXPECT_EQ(ClientAddress("10.0.0.5", "203.0.113.9, 198.51.100.1", trusted), "198.51.100.1");
  EXPECT_EQ(ClientAddress("127.0.0.1", " 198.51.100.2 ", trusted), "198.51.100.2");
  // A trusted peer without the header, or with garbage in it, is the caller itself.
  EXPECT_EQ(ClientAddress("10.0.0.5", "", trusted), "10.0.0.5");
  EXPECT_EQ(ClientAddress("10.0.0.5", "1.2.3.4, junk", trusted), "10.0.0.5");
  EXPECT_EQ(ClientAddress("10.0.0.5", "198.51.100.1", {}), "10.0.0.5");
}

TEST(ClientAddressTest, Ipv6CountsByItsSlash64) {
  EXPECT_EQ(ClientAddress("2001:db8:1:2:aaaa::1", "", {}), "2001:db8:1:2::/64");
  EXPECT_EQ(ClientAddress("2001:db8:1:2:bbbb::9", "", {}), "2001:db8:1:2::/64");
  EXPECT_EQ(ClientAddress("::ffff:192.0.2.1", "", {}), "192.0.2.1");
}

TEST(GrpcPeerAddressTest, EveryForm) {
  EXPECT_EQ(GrpcPeerAddress("ipv4:127.0.0.2:50000"), "127.0.0.2");
  EXPECT_EQ(GrpcPeerAddress("ipv6:[::1]:50000"), "::1");
  EXPECT_EQ(GrpcPeerAddress("ipv6:%5B::1%5D:50000"), "::1");
  EXPECT_EQ(GrpcPeerAddress("unix:/tmp/s"), "unix:/tmp/s");
}

TEST(PeerLimitsTest, IdentifyKeysByAddressWithTheDefaultQuota) {
  PeerLimitOptions options;
  options.quota.requests_per_s = 7;
  options.trusted_proxies = Trusted({"127.0.0.1"});
  PeerLimits limits(options);
  const absl::StatusOr<Caller> direct = limits.Identify("192.0.2.1", "198.51.100.1");
  ASSERT_TRUE(direct.ok());
  EXPECT_EQ(direct->key, "addr:192.0.2.1");
  EXPECT_EQ(direct->quota.requests_per_s, 7);
  EXPECT_TRUE(direct->venue_id.empty());
  EXPECT_EQ(limits.Identify("127.0.0.1", "198.51.100.1")->key, "addr:198.51.100.1");
}

// An app key: its own quotas (0 = the default), its venue only; unknown, malformed and
// revoked keys are refused without showing the secret; --require-api-key.
TEST(PeerLimitsTest, AppKeys) {
  const std::string secret = "xk_0123456789abcdef_" + std::string(32, 'a');
  ASSERT_EQ(AppKeyId(secret), "0123456789abcdef");
  AppKeys keys;
  AppKeys::Key key;
  key.venue_id = "mall";
  key.secret_sha256 = Sha256Hex(secret);
  key.quota.sessions_per_peer = 500;
  key.quota.session_starts_per_min = 0;  // the default
  key.quota.requests_per_s = 0;
  key.quota.bytes_per_s = 0;
  keys.Replace({{"0123456789abcdef", key}});
  PeerLimitOptions options;
  options.quota.session_starts_per_min = 42;
  PeerLimits limits(options, nullptr, &keys);

  auto caller = limits.Identify("192.0.2.1", "", secret);
  ASSERT_TRUE(caller.ok()) << caller.status();
  EXPECT_EQ(caller->key, "key:0123456789abcdef");
  EXPECT_EQ(caller->quota.sessions_per_peer, 500);
  EXPECT_EQ(caller->quota.session_starts_per_min, 42);
  EXPECT_TRUE(CheckVenue(*caller, "mall").ok());
  EXPECT_EQ(CheckVenue(*caller, "other").code(), absl::StatusCode::kPermissionDenied);

  const std::string wrong = "xk_0123456789abcdef_" + std::string(32, 'b');
  for (const std::string& bad : {wrong, std::string("xk_short"), std::string("hello"),
                                 "xk_fedcba9876543210_" + std::string(32, 'a')}) {
    auto refused = limits.Identify("192.0.2.1", "", bad);
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnauthenticated) << bad;
    const std::string secret_part = bad.size() > 20 ? bad.substr(20) : bad;
    EXPECT_EQ(refused.status().message().find(secret_part), std::string::npos) << bad;
  }
  key.revoked = true;
  keys.Replace({{"0123456789abcdef", key}});
  auto revoked = limits.Identify("192.0.2.1", "", secret);
  EXPECT_EQ(revoked.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(revoked.status().message().find("revoked"), std::string::npos);

  options.require_api_key = true;
  PeerLimits strict(options, nullptr, &keys);
  auto anonymous = strict.Identify("192.0.2.1", "");
  EXPECT_EQ(anonymous.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(anonymous.status().message().find("x-api-key"), std::string::npos);
}

TEST(TokenBucketTest, RefillsAtItsRateUpToItsBurst) {
  TokenBucket b;
  const auto t0 = Clock::time_point{} + seconds(100);
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(b.Take(1, 1.0, 5, t0)) << i;
  auto wait = b.Take(1, 1.0, 5, t0);
  ASSERT_TRUE(wait);
  EXPECT_EQ(*wait, milliseconds(1000));
  EXPECT_FALSE(b.Take(1, 1.0, 5, t0 + milliseconds(1000)));
  EXPECT_TRUE(b.Take(1, 1.0, 5, t0 + milliseconds(1500)));
  // Long idle: full, never more than the burst.
  EXPECT_TRUE(b.Full(1.0, 5, t0 + seconds(60)));
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(b.Take(1, 1.0, 5, t0 + seconds(60))) << i;
  EXPECT_TRUE(b.Take(1, 1.0, 5, t0 + seconds(60)));
}

TEST(TokenBucketTest, AClockGoingBackAddsNothing) {
  TokenBucket b;
  const auto t0 = Clock::time_point{} + seconds(100);
  EXPECT_FALSE(b.Take(2, 1.0, 2, t0));
  EXPECT_TRUE(b.Take(1, 1.0, 2, t0 - seconds(50)));
}

TEST(PeerLimitsTest, EachCallerHasItsOwnBuckets) {
  MetricsRegistry metrics;
  DeclareServerMetrics(&metrics, "test");
  PeerLimits limits({}, &metrics);
  Caller flood{"addr:127.0.0.1", {}, ""};
  flood.quota.session_starts_per_min = 10;
  Caller visitor{"addr:127.0.0.2", flood.quota, ""};
  const auto t0 = Clock::time_point{} + seconds(100);
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(limits.TakeSessionStart(flood, t0).ok()) << i;
  absl::Status refused = limits.TakeSessionStart(flood, t0);
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(refused.message().find("--session-starts-per-peer-per-min"), std::string::npos);
  EXPECT_NE(refused.message().find("127.0.0.1"), std::string::npos);
  ASSERT_TRUE(RetryAfter(refused));
  EXPECT_EQ(*RetryAfter(refused), milliseconds(6000));  // 10 per minute: one each 6 s
  EXPECT_TRUE(limits.TakeSessionStart(visitor, t0).ok());
  EXPECT_EQ(metrics.Value(metric::kLimitRefusals, {{"limit", "session_starts_per_peer"}}), 1);
  // Requests and bytes are buckets of their own.
  EXPECT_TRUE(limits.TakeRequest(flood, t0).ok());
  EXPECT_TRUE(limits.TakeBytes(flood, 1000, t0).ok());
}

TEST(PeerLimitsTest, RequestsAndBytes) {
  PeerLimits limits;
  Caller c{"addr:192.0.2.1", {}, ""};
  c.quota.requests_per_s = 5;  // burst 10
  c.quota.bytes_per_s = 65536;  // burst 256 KiB
  const auto t0 = Clock::time_point{} + seconds(100);
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(limits.TakeRequest(c, t0).ok()) << i;
  EXPECT_EQ(limits.TakeRequest(c, t0).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(limits.TakeRequest(c, t0 + milliseconds(200)).ok());
  EXPECT_TRUE(limits.TakeBytes(c, 4 * 65536, t0).ok());
  absl::Status refused = limits.TakeBytes(c, 1000, t0);
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(refused.message().find("bytes_per_peer"), std::string::npos);
}

TEST(PeerLimitsTest, SweepForgetsIdleCallers) {
  PeerLimits limits;
  const auto t0 = Clock::time_point{} + seconds(100);
  for (int i = 0; i < 100; ++i) {
    EXPECT_TRUE(limits.TakeRequest({"addr:10.0.0." + std::to_string(i), {}, ""}, t0).ok());
  }
  EXPECT_EQ(limits.size(), 100u);
  EXPECT_EQ(limits.Sweep(t0), 0);
  EXPECT_EQ(limits.Sweep(t0 + seconds(5)), 100);
  EXPECT_EQ(limits.size(), 0u);
}

TEST(QuotaOptionsTest, Ranges) {
  std::string why;
  EXPECT_TRUE(QuotaOptions{}.IsValid(&why));
  QuotaOptions q;
  q.sessions_per_peer = 0;
  EXPECT_FALSE(q.IsValid(&why));
  EXPECT_NE(why.find("--max-sessions-per-peer"), std::string::npos);
  q = {};
  q.bytes_per_s = 100;
  EXPECT_FALSE(q.IsValid(&why));
}

}  // namespace
}  // namespace xins::server
