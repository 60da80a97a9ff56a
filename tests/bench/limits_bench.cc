// The cost of the per-caller quotas (server/.../peer_limits.h) on every visitor call: a token
// bucket's take for one caller among many, from one thread and from several at once (the
// shards' mutexes), and a caller's identification (its address parsed, an X-Forwarded-For hop
// from a trusted proxy). Run: build/bench/limits_bench.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "xins/server/peer_limits.h"

namespace {

using xins::server::Caller;
using xins::server::PeerLimits;

std::vector<Caller> Callers(int n) {
  std::vector<Caller> out;
  xins::server::QuotaOptions generous;
  generous.requests_per_s = generous.bytes_per_s = 1e12;  // measure the take, not a refusal
  for (int i = 0; i < n; ++i) {
    out.push_back({"addr:10.0." + std::to_string(i / 250) + "." + std::to_string(i % 250),
                   generous, ""});
  }
  return out;
}

// One limit checked (TakeRequest), callers in turn; state.range(0) callers known.
void BM_TakeRequest(benchmark::State& state) {
  static PeerLimits limits;
  const std::vector<Caller> callers = Callers(static_cast<int>(state.range(0)));
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(limits.TakeRequest(callers[i]));
    i = (i + 1) % callers.size();
  }
}
BENCHMARK(BM_TakeRequest)->Arg(1)->Arg(1000)->Arg(100000)->Threads(1)->Threads(2)->UseRealTime();

// A Track message's bytes.
void BM_TakeBytes(benchmark::State& state) {
  static PeerLimits limits;
  const std::vector<Caller> callers = Callers(1000);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(limits.TakeBytes(callers[i], 4000));
    i = (i + 1) % callers.size();
  }
}
BENCHMARK(BM_TakeBytes)->Threads(1)->Threads(2)->UseRealTime();

// Who calls: the peer's address, through a trusted proxy's X-Forwarded-For.
void BM_Identify(benchmark::State& state) {
  xins::server::PeerLimitOptions options;
  options.trusted_proxies.push_back(*xins::server::Cidr::Parse("10.0.0.0/8"));
  const PeerLimits limits(options);
  const bool forwarded = state.range(0) != 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        limits.Identify(forwarded ? "10.1.2.3" : "192.0.2.7",
                        forwarded ? "203.0.113.9, 198.51.100.7" : ""));
  }
}
BENCHMARK(BM_Identify)->Arg(0)->Arg(1);

}  // namespace
