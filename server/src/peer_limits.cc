#include "xins/server/peer_limits.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include <boost/asio/ip/address.hpp>
#include <openssl/evp.h>

#include "absl/strings/cord.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/ascii.h"
#include "xins/server/auth.h"
#include "xins/server/metrics.h"

namespace xins::server {
namespace {

constexpr char kRetryAfterPayload[] = "type.xins.dev/retry-after-ms";

// `text` as 16 bytes (IPv4 as ::ffff:a.b.c.d); nullopt when it is not an IP address.
std::optional<std::array<uint8_t, 16>> AddressBytes(std::string_view text) {
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(std::string(text), ec);
  if (ec) return std::nullopt;
  if (address.is_v4()) {
    return boost::asio::ip::make_address_v6(boost::asio::ip::v4_mapped, address.to_v4())
        .to_bytes();
  }
  return address.to_v6().to_bytes();
}

bool SamePrefix(const std::array<uint8_t, 16>& a, const std::array<uint8_t, 16>& b, int bits) {
  for (int i = 0; i < 16 && bits > 0; ++i, bits -= 8) {
    const uint8_t mask = bits >= 8 ? 0xff : static_cast<uint8_t>(0xff << (8 - bits));
    if ((a[i] & mask) != (b[i] & mask)) return false;
  }
  return true;
}

// An address as its quota key: IPv4 as it is, IPv6 as its /64.
std::string QuotaAddress(std::string_view text) {
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(std::string(text), ec);
  if (ec) return std::string(text);
  if (address.is_v4()) return address.to_string();
  const auto v6 = address.to_v6();
  if (v6.is_v4_mapped()) {
    return boost::asio::ip::make_address_v4(boost::asio::ip::v4_mapped, v6).to_string();
  }
  auto bytes = v6.to_bytes();
  std::fill(bytes.begin() + 8, bytes.end(), 0);
  return boost::asio::ip::make_address_v6(bytes).to_string() + "/64";
}

// 2097152, 0.5, 1.33: whole numbers in full, others to two decimals.
std::string Rounded(double v) {
  if (v == std::floor(v)) return absl::StrFormat("%.0f", v);
  return absl::StrFormat("%.2f", v);
}

// The three token buckets of a caller: their metric label, what they count, their flag, the
// quota field, and the rate and burst that field gives (see the header).
struct BucketRate {
  double per_s, burst;
};
struct BucketRule {
  const char* limit;
  const char* what;
  const char* flag;
  double QuotaOptions::*quota;
  BucketRate (*rate)(const QuotaOptions& q);
};
enum { kStarts = 0, kRequests = 1, kBytes = 2 };
constexpr BucketRule kRules[] = {
    {"session_starts_per_peer", "new sessions per minute", "--session-starts-per-peer-per-min",
     &QuotaOptions::session_starts_per_min,
     [](const QuotaOptions& q) {
       return BucketRate{q.session_starts_per_min / 60.0, std::max(1.0, q.session_starts_per_min)};
     }},
    {"requests_per_peer", "locate requests per second", "--requests-per-peer-per-s",
     &QuotaOptions::requests_per_s,
     [](const QuotaOptions& q) { return BucketRate{q.requests_per_s, std::max(1.0, 2 * q.requests_per_s)}; }},
    {"bytes_per_peer", "request bytes per second", "--bytes-per-peer-per-s",
     &QuotaOptions::bytes_per_s,
     [](const QuotaOptions& q) { return BucketRate{q.bytes_per_s, 4 * q.bytes_per_s}; }},
};

}  // namespace

absl::StatusOr<Cidr> Cidr::Parse(std::string_view text_view) {
  const std::string text(text_view);  // absl here takes its own string_view, not std's
  const size_t slash = text.find('/');
  const std::string address = text.substr(0, slash);
  auto bytes = AddressBytes(address);
  if (!bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", text, "' is not an address block (e.g. 10.0.0.0/8, ::1/128)"));
  }
  Cidr out;
  out.bytes = *bytes;
  const bool v4 = address.find(':') == std::string::npos;
  int bits = v4 ? 32 : 128;
  if (slash != std::string::npos &&
      (!absl::SimpleAtoi(text.substr(slash + 1), &bits) || bits < 0 || bits > (v4 ? 32 : 128))) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", text, "': the prefix length must be 0..", v4 ? 32 : 128));
  }
  out.prefix_bits = v4 ? 96 + bits : bits;
  return out;
}

bool Cidr::Contains(std::string_view address) const {
  auto b = AddressBytes(address);
  return b && SamePrefix(bytes, *b, prefix_bits);
}

std::string ClientAddress(std::string_view tcp_peer, std::string_view forwarded_for,
                          const std::vector<Cidr>& trusted) {
  if (!forwarded_for.empty() &&
      std::any_of(trusted.begin(), trusted.end(),
                  [&](const Cidr& c) { return c.Contains(tcp_peer); })) {
    const size_t comma = forwarded_for.rfind(',');
    std::string last(comma == std::string_view::npos ? forwarded_for
                                                     : forwarded_for.substr(comma + 1));
    absl::StripAsciiWhitespace(&last);
    if (AddressBytes(last)) return QuotaAddress(last);
  }
  return QuotaAddress(tcp_peer);
}

std::string GrpcPeerAddress(std::string_view peer_view) {
  const std::string peer(peer_view);
  if (absl::StartsWith(peer, "ipv4:")) {
    const std::string rest = peer.substr(5);
    return rest.substr(0, rest.rfind(':'));
  }
  if (!absl::StartsWith(peer, "ipv6:")) return peer;
  std::string text = peer.substr(5);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"%5B", "["}, {"%5D", "]"},
                                 {"%5b", "["}, {"%5d", "]"}}) {
    for (size_t at; (at = text.find(from)) != std::string::npos;) text.replace(at, 3, to);
  }
  const size_t open = text.find('['), close = text.find(']');
  if (open == std::string::npos || close == std::string::npos || close < open) return text;
  return text.substr(open + 1, close - open - 1);
}

void SetRetryAfter(absl::Status* status, std::chrono::milliseconds delay) {
  status->SetPayload(kRetryAfterPayload, absl::Cord(absl::StrCat(delay.count())));
}

std::optional<std::chrono::milliseconds> RetryAfter(const absl::Status& status) {
  auto payload = status.GetPayload(kRetryAfterPayload);
  int64_t ms = 0;
  if (!payload || !absl::SimpleAtoi(std::string(*payload), &ms)) return std::nullopt;
  return std::chrono::milliseconds(ms);
}

bool QuotaOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    *why = m;
    return false;
  };
  if (sessions_per_peer < 1) return fail("--max-sessions-per-peer must be at least 1");
  if (!(session_starts_per_min > 0)) {
    return fail("--session-starts-per-peer-per-min must be more than 0");
  }
  if (!(requests_per_s > 0)) return fail("--requests-per-peer-per-s must be more than 0");
  if (!(bytes_per_s >= 65536)) return fail("--bytes-per-peer-per-s must be at least 65536");
  return true;
}

std::optional<std::chrono::milliseconds> TokenBucket::Take(double n, double rate, double burst,
                                                           Clock::time_point now) {
  if (tokens_ < 0) {
    tokens_ = burst;
  } else if (now > last_) {
    tokens_ = std::min(burst, tokens_ + rate * std::chrono::duration<double>(now - last_).count());
  }
  last_ = std::max(last_, now);
  // A request larger than the burst can never pass whole; it passes once the bucket is full.
  const double need = std::min(n, burst);
  if (tokens_ >= need) {
    tokens_ -= n;
    return std::nullopt;
  }
  return std::chrono::milliseconds(
      static_cast<int64_t>(std::ceil(1000.0 * (need - tokens_) / rate)));
}

bool TokenBucket::Full(double rate, double burst, Clock::time_point now) const {
  if (tokens_ < 0) return true;
  const double elapsed = now > last_ ? std::chrono::duration<double>(now - last_).count() : 0;
  return tokens_ + rate * elapsed >= burst;
}

absl::Status CheckVenue(const Caller& caller, std::string_view venue_id) {
  if (caller.venue_id.empty() || caller.venue_id == venue_id) return absl::OkStatus();
  return absl::PermissionDeniedError(
      absl::StrCat("this app key (", caller.key, ") is venue '", caller.venue_id,
                   "''s, not '", std::string(venue_id.substr(0, 64)),
                   "''s; use that venue's key"));
}

std::string Sha256Hex(std::string_view text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  EVP_Digest(text.data(), text.size(), digest, &size, EVP_sha256(), nullptr);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < size; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

std::optional<std::string> AppKeyId(std::string_view secret) {
  auto hex = [](std::string_view s) {
    return std::all_of(s.begin(), s.end(),
                       [](char c) { return absl::ascii_isdigit(c) || (c >= 'a' && c <= 'f'); });
  };
  if (secret.size() != 3 + 16 + 1 + 32 || secret.substr(0, 3) != "xk_" || secret[19] != '_' ||
      !hex(secret.substr(3, 16)) || !hex(secret.substr(20))) {
    return std::nullopt;
  }
  return std::string(secret.substr(3, 16));
}

void AppKeys::Replace(std::unordered_map<std::string, Key> keys) {
  std::lock_guard<std::mutex> lock(mu_);
  keys_.swap(keys);
}

absl::StatusOr<std::pair<std::string, AppKeys::Key>> AppKeys::Find(
    std::string_view secret) const {
  const std::optional<std::string> id = AppKeyId(secret);
  if (!id) {
    return absl::UnauthenticatedError(
        "the x-api-key header is not an app key (xk_ and 49 more characters, as "
        "MapAdmin.CreateApiKey answers it)");
  }
  const std::string hash = Sha256Hex(secret);
  std::lock_guard<std::mutex> lock(mu_);
  auto it = keys_.find(*id);
  if (it == keys_.end() || !ConstantTimeEquals(hash, it->second.secret_sha256)) {
    return absl::UnauthenticatedError(absl::StrCat(
        "unknown app key xk_", *id, "_... (x-api-key); ask the venue's operator for a key"));
  }
  if (it->second.revoked) {
    return absl::UnauthenticatedError(
        absl::StrCat("app key xk_", *id, "_... was revoked; ask the venue's operator for a new one"));
  }
  return *it;
}

absl::StatusOr<Caller> PeerLimits::Identify(std::string_view tcp_peer,
                                            std::string_view forwarded_for,
                                            std::string_view api_key) const {
  if (!api_key.empty()) {
    if (!keys_) return absl::UnauthenticatedError("this xinsd takes no app keys");
    auto found = keys_->Find(api_key);
    if (!found.ok()) return found.status();
    Caller caller{"key:" + found->first, options_.quota, found->second.venue_id};
    const QuotaOptions& own = found->second.quota;
    if (own.sessions_per_peer > 0) caller.quota.sessions_per_peer = own.sessions_per_peer;
    if (own.session_starts_per_min > 0) {
      caller.quota.session_starts_per_min = own.session_starts_per_min;
    }
    if (own.requests_per_s > 0) caller.quota.requests_per_s = own.requests_per_s;
    if (own.bytes_per_s > 0) caller.quota.bytes_per_s = own.bytes_per_s;
    return caller;
  }
  if (options_.require_api_key) {
    return absl::UnauthenticatedError(
        "this xinsd takes visitor calls with an app key only (--require-api-key): send it in "
        "the x-api-key header (gRPC: metadata); the venue's operator issues keys with "
        "MapAdmin.CreateApiKey");
  }
  return Caller{"addr:" + ClientAddress(tcp_peer, forwarded_for, options_.trusted_proxies),
                options_.quota, ""};
}

PeerLimits::Shard& PeerLimits::ShardOf(const std::string& key) {
  return shards_[std::hash<std::string>()(key) % kShards];
}

void PeerLimits::CountRefusal(const char* limit) const {
  if (metrics_) metrics_->Add(metric::kLimitRefusals, {{"limit", limit}});
}

absl::Status PeerLimits::Take(const Caller& caller, int which, double n,
                              Clock::time_point now) {
  const BucketRule& rule = kRules[which];
  const BucketRate rate = rule.rate(caller.quota);
  std::optional<std::chrono::milliseconds> wait;
  {
    Shard& shard = ShardOf(caller.key);
    std::lock_guard<std::mutex> lock(shard.mu);
    Buckets& b = shard.callers[caller.key];
    b.quota = caller.quota;
    wait = b.bucket[which].Take(n, rate.per_s, rate.burst, now);
  }
  if (!wait) return absl::OkStatus();
  CountRefusal(rule.limit);
  absl::Status refused = absl::ResourceExhaustedError(absl::StrCat(
      caller.key, " is over its quota of ", Rounded(caller.quota.*rule.quota), " ", rule.what,
      " (", rule.limit, ", ", rule.flag, "); retry in ", wait->count(), " ms"));
  SetRetryAfter(&refused, *wait);
  return refused;
}

absl::Status PeerLimits::TakeSessionStart(const Caller& caller, Clock::time_point now) {
  return Take(caller, kStarts, 1, now);
}
absl::Status PeerLimits::TakeRequest(const Caller& caller, Clock::time_point now) {
  return Take(caller, kRequests, 1, now);
}
absl::Status PeerLimits::TakeBytes(const Caller& caller, size_t bytes, Clock::time_point now) {
  return Take(caller, kBytes, static_cast<double>(bytes), now);
}

int PeerLimits::Sweep(Clock::time_point now) {
  int dropped = 0;
  for (Shard& shard : shards_) {
    std::lock_guard<std::mutex> lock(shard.mu);
    for (auto it = shard.callers.begin(); it != shard.callers.end();) {
      const Buckets& b = it->second;
      bool idle = true;
      for (int which = 0; which < 3; ++which) {
        const BucketRate rate = kRules[which].rate(b.quota);
        idle = idle && b.bucket[which].Full(rate.per_s, rate.burst, now);
      }
      if (idle) {
        it = shard.callers.erase(it);
        ++dropped;
      } else {
        ++it;
      }
    }
  }
  return dropped;
}

size_t PeerLimits::size() const {
  size_t n = 0;
  for (const Shard& shard : shards_) {
    std::lock_guard<std::mutex> lock(shard.mu);
    n += shard.callers.size();
  }
  return n;
}

}  // namespace xins::server
