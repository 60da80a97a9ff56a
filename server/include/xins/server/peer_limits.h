// Per-caller quotas for the visitor calls (Locator.Track and Locate, the HTTP session API and
// /v1/locate), so that one misbehaving client cannot lock every other visitor out
// (docs/design.md, "Quotas"). A caller is what it cannot forge:
//   - its app key (x-api-key) when it sends one (AppKeys): the key's own quotas apply, and it
//     works for its venue only; an unknown or revoked key is UNAUTHENTICATED;
//   - else its address: the TCP peer, or, when the peer is a trusted proxy (--trusted-proxy),
//     the last hop of the X-Forwarded-For it sends. An IPv6 address counts by its /64, the
//     block one host can pick addresses from.
// What a caller sends itself (TrackStart.device_id) keys nothing here.
//
// Four limits, each with a flag, a default and a count of its refusals in
// xins_limit_refusals_total{limit}:
//   sessions_per_peer       live sessions (SessionRegistry counts them; the limit is here)
//   session_starts_per_peer new sessions per minute: a token bucket (rate and burst the same
//                           count, so an idle caller may start that many at once)
//   requests_per_peer       Locate (and route) calls per second, a token bucket with a burst of
//                           twice the rate
//   bytes_per_peer          request bytes per second of every visitor call (a Track stream's
//                           messages too), a token bucket with a burst of 4 s
// A refusal is RESOURCE_EXHAUSTED naming the limit and its flag, with a retry delay
// (SetRetryAfter) that HTTP answers as Retry-After and gRPC as grpc-retry-pushback-ms.
#ifndef XINS_SERVER_PEER_LIMITS_H_
#define XINS_SERVER_PEER_LIMITS_H_

#include <array>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace xins::server {

class MetricsRegistry;

// An address block, "10.0.0.0/8", "::1/128" or one address ("127.0.0.1" = /32).
struct Cidr {
  std::array<uint8_t, 16> bytes{};  // IPv4 as its IPv4-mapped IPv6 address
  int prefix_bits = 128;
  static absl::StatusOr<Cidr> Parse(std::string_view text);
  bool Contains(std::string_view address) const;
};

// The address a caller's quota is kept under: `tcp_peer` (an IP address), or the last hop of
// `forwarded_for` (an X-Forwarded-For value) when `tcp_peer` is within one of `trusted` and
// that hop is an IP address. IPv6 addresses become their /64 ("2001:db8:1:2::/64").
std::string ClientAddress(std::string_view tcp_peer, std::string_view forwarded_for,
                          const std::vector<Cidr>& trusted);

// The IP address of a gRPC peer string ("ipv4:127.0.0.1:5000", "ipv6:[::1]:5000",
// "ipv6:%5B::1%5D:5000"); the string itself for other transports ("unix:...").
std::string GrpcPeerAddress(std::string_view grpc_peer);

// A retry delay carried by a status (a payload), for the transports to answer.
void SetRetryAfter(absl::Status* status, std::chrono::milliseconds delay);
std::optional<std::chrono::milliseconds> RetryAfter(const absl::Status& status);

struct QuotaOptions {
  int sessions_per_peer = 64;             // --max-sessions-per-peer, >= 1
  double session_starts_per_min = 60;     // --session-starts-per-peer-per-min, > 0
  double requests_per_s = 20;             // --requests-per-peer-per-s, > 0
  double bytes_per_s = 2 * 1024 * 1024;   // --bytes-per-peer-per-s, >= 65536
  bool IsValid(std::string* why) const;
};

// A caller's quota: its key in the tables and the limits that apply to it.
struct Caller {
  std::string key;          // "addr:127.0.0.1", "key:<app key id>"
  QuotaOptions quota;
  std::string venue_id;     // an app key's venue: the only one it may use; empty = any
};

// OK when `caller` may use venue `venue_id`; PERMISSION_DENIED for an app key of another venue.
absl::Status CheckVenue(const Caller& caller, std::string_view venue_id);

// The SHA-256 of `text` as 64 lowercase hex characters (how app keys are stored).
std::string Sha256Hex(std::string_view text);

// An app key's secret, as CreateApiKey answers it: "xk_" + its 16-hex id + "_" + 32 hex
// characters. The id of a secret of that form (nullopt otherwise).
std::optional<std::string> AppKeyId(std::string_view secret);

// The app keys xinsd knows (MapAdmin's, from the store), by id. AdminCore loads them at start
// and after every change (CreateApiKey, RevokeApiKey, DeleteVenue), so a revoked key stops
// working at once. Thread-safe.
class AppKeys {
 public:
  struct Key {
    std::string venue_id;
    std::string secret_sha256;
    // The key's own quotas; 0 in a field = the server's default.
    QuotaOptions quota;
    bool revoked = false;
  };
  void Replace(std::unordered_map<std::string, Key> keys);
  // The key `secret` is (its SHA-256 compared in constant time); UNAUTHENTICATED for a
  // malformed, unknown or revoked one, without showing the secret.
  absl::StatusOr<std::pair<std::string, Key>> Find(std::string_view secret) const;

 private:
  mutable std::mutex mu_;
  std::unordered_map<std::string, Key> keys_;
};

// A token bucket: `rate` tokens per second up to `burst`; starts full.
class TokenBucket {
 public:
  using Clock = std::chrono::steady_clock;
  // Takes `n` tokens if there are; else takes none and says how long until there would be.
  std::optional<std::chrono::milliseconds> Take(double n, double rate, double burst,
                                                Clock::time_point now);
  // Full again (as an idle caller's would be) at `now`.
  bool Full(double rate, double burst, Clock::time_point now) const;

 private:
  double tokens_ = -1;  // < 0: never used (full)
  Clock::time_point last_{};
};

struct PeerLimitOptions {
  QuotaOptions quota;                 // of every caller without an app key
  std::vector<Cidr> trusted_proxies;  // --trusted-proxy: whose X-Forwarded-For is believed
  bool require_api_key = false;       // --require-api-key: visitor calls need an app key
};

// Who calls, and the buckets of every caller, in shards, each behind its own mutex.
// Thread-safe.
class PeerLimits {
 public:
  using Clock = TokenBucket::Clock;
  // `metrics` (optional) counts the refusals; `keys` (optional): the app keys callers may send.
  explicit PeerLimits(PeerLimitOptions options = {}, MetricsRegistry* metrics = nullptr,
                      const AppKeys* keys = nullptr)
      : options_(std::move(options)), metrics_(metrics), keys_(keys) {}

  // The caller of a call from `tcp_peer` (an IP address) that carries `forwarded_for` (its
  // X-Forwarded-For header or metadata) and `api_key` (x-api-key), each empty when absent:
  // the key's when there is one (UNAUTHENTICATED if it is not a live key), else the address's
  // (ClientAddress) with the default quota, unless require_api_key (then UNAUTHENTICATED
  // naming the header).
  absl::StatusOr<Caller> Identify(std::string_view tcp_peer, std::string_view forwarded_for,
                                  std::string_view api_key = {}) const;

  // Each is OK, or RESOURCE_EXHAUSTED with a retry delay (and the refusal counted).
  absl::Status TakeSessionStart(const Caller& caller, Clock::time_point now = Clock::now());
  absl::Status TakeRequest(const Caller& caller, Clock::time_point now = Clock::now());
  absl::Status TakeBytes(const Caller& caller, size_t bytes, Clock::time_point now = Clock::now());

  // Forgets callers whose buckets are all full again; returns how many. The server runs it
  // with the session sweep, so the tables hold only recent callers.
  int Sweep(Clock::time_point now);
  size_t size() const;

  // Counts a refusal of `limit` (the sessions_per_peer one is the registry's).
  void CountRefusal(const char* limit) const;

 private:
  // Indexes the three buckets: 0 session starts, 1 requests, 2 bytes (kRules in the .cc).
  struct Buckets {
    std::array<TokenBucket, 3> bucket;
    QuotaOptions quota;
  };
  struct Shard {
    mutable std::mutex mu;
    std::unordered_map<std::string, Buckets> callers;
  };
  static constexpr size_t kShards = 16;
  Shard& ShardOf(const std::string& key);
  absl::Status Take(const Caller& caller, int which, double n, Clock::time_point now);

  const PeerLimitOptions options_;
  MetricsRegistry* metrics_;
  const AppKeys* keys_;
  std::array<Shard, kShards> shards_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_PEER_LIMITS_H_
