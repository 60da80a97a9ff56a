// SessionRegistry: the session lifecycle behind Track resume (session_registry.h).
#include "xins/server/session_registry.h"

#include "xins/server/metrics.h"

#include <gtest/gtest.h>

#include <vector>

namespace xins::server {
namespace {

using std::chrono::seconds;

struct Ends {
  std::vector<absl::Status> statuses;
  SessionRegistry::Terminate Fn() {
    return [this](const absl::Status& s) { statuses.push_back(s); };
  }
};

SessionRegistry::Entry GrpcEntry(const std::string& venue, Ends* ends,
                                 const std::string& client = "", Caller caller = {}) {
  SessionRegistry::Entry e;
  e.transport = "grpc";
  e.client = client.empty() ? RandomHexId() : client;
  e.caller = std::move(caller);
  e.started.set_venue_id(venue);
  e.started.set_map_version(3);
  e.started.set_seed(42);
  e.terminate = ends->Fn();
  return e;
}

RegistryOptions Options(size_t max_sessions = 10, int idle_s = 300, int max_duration_s = 0) {
  RegistryOptions o;
  o.max_sessions = max_sessions;
  o.idle_timeout = seconds(idle_s);
  o.max_duration = seconds(max_duration_s);
  return o;
}

TEST(SessionRegistry, AddGivesDistinctUnguessableIdsAndTokens) {
  SessionRegistry r(Options());
  Ends ends;
  auto a = r.Add(GrpcEntry("mall", &ends));
  auto b = r.Add(GrpcEntry("mall", &ends));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->started.session_id().size(), 32u);
  EXPECT_EQ(a->started.resume_token().size(), 32u);
  EXPECT_NE(a->started.session_id(), b->started.session_id());
  EXPECT_NE(a->started.resume_token(), b->started.resume_token());
  EXPECT_NE(a->started.session_id(), a->started.resume_token());
  EXPECT_NE(a->attachment, b->attachment);
  EXPECT_EQ(a->started.seed(), 42u);
  EXPECT_FALSE(a->started.resumed());
  EXPECT_EQ(r.CountForVenue("mall"), 2);
  EXPECT_EQ(r.CountForVersion("mall", 3), 2);
}

TEST(SessionRegistry, MaxSessionsIsResourceExhaustedAndCountsDetachedOnes) {
  SessionRegistry r(Options(2));
  Ends ends;
  auto a = r.Add(GrpcEntry("mall", &ends));
  ASSERT_TRUE(r.Add(GrpcEntry("mall", &ends)).ok());
  r.Detach(a->started.session_id(), a->attachment);
  auto c = r.Add(GrpcEntry("mall", &ends));
  EXPECT_EQ(c.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(c.status().message().find("--max-sessions"), std::string::npos);
  r.Remove(a->started.session_id(), a->attachment);
  EXPECT_TRUE(r.Add(GrpcEntry("mall", &ends)).ok());
}

TEST(SessionRegistry, OneClientGetsAtMostItsShare) {
  RegistryOptions o = Options(10);
  o.max_sessions_per_client = 2;
  SessionRegistry r(o);
  Ends ends;
  auto a = r.Add(GrpcEntry("mall", &ends, "phone-1"));
  ASSERT_TRUE(r.Add(GrpcEntry("mall", &ends, "phone-1")).ok());
  auto third = r.Add(GrpcEntry("mall", &ends, "phone-1"));
  EXPECT_EQ(third.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(third.status().message().find("phone-1"), std::string::npos);
  EXPECT_NE(third.status().message().find("--max-sessions-per-client"), std::string::npos);
  EXPECT_EQ(r.CheckRoom("phone-1", {}).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(r.CheckRoom("phone-2", {}).ok());
  EXPECT_TRUE(r.Add(GrpcEntry("mall", &ends, "phone-2")).ok());  // other clients are not held up
  r.Remove(a->started.session_id(), a->attachment);
  EXPECT_TRUE(r.Add(GrpcEntry("mall", &ends, "phone-1")).ok());
}

// The limit that a client cannot dodge by naming itself anew: per caller (its address or app
// key), whatever device ids it sends; each refusal is counted by limit.
TEST(SessionRegistry, OneCallerGetsAtMostItsQuota) {
  MetricsRegistry metrics;
  DeclareServerMetrics(&metrics, "test");
  SessionRegistry r(Options(100), &metrics);
  Ends ends;
  Caller flood{"addr:127.0.0.1", {}, ""};
  flood.quota.sessions_per_peer = 3;
  std::vector<SessionRegistry::Attached> added;
  for (int i = 0; i < 3; ++i) {
    auto a = r.Add(GrpcEntry("mall", &ends, "", flood));  // a new device id each time
    ASSERT_TRUE(a.ok()) << i;
    added.push_back(*a);
  }
  auto refused = r.Add(GrpcEntry("mall", &ends, "", flood));
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(refused.status().message().find("--max-sessions-per-peer"), std::string::npos);
  EXPECT_NE(refused.status().message().find("127.0.0.1"), std::string::npos);
  EXPECT_TRUE(RetryAfter(refused.status()).has_value());
  EXPECT_EQ(r.CheckRoom("any", flood).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(r.CheckRoom("any", Caller{"addr:127.0.0.2", flood.quota, ""}).ok());
  EXPECT_EQ(metrics.Value(metric::kLimitRefusals, {{"limit", "sessions_per_peer"}}), 2);
  r.Remove(added[0].started.session_id(), added[0].attachment);
  EXPECT_TRUE(r.Add(GrpcEntry("mall", &ends, "", flood)).ok());
}

TEST(SessionRegistry, ResumeChecksIdTokenAndTransport) {
  SessionRegistry r(Options());
  Ends ends;
  auto a = r.Add(GrpcEntry("mall", &ends));
  const std::string id = a->started.session_id();
  r.Detach(id, a->attachment);
  EXPECT_EQ(r.detached(), 1u);

  Ends resumed_ends;
  EXPECT_EQ(r.Resume("0123", a->started.resume_token(), "grpc", resumed_ends.Fn()).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(r.Resume(id, "not-the-token", "grpc", resumed_ends.Fn()).status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(r.Resume(id, a->started.resume_token(), "http", resumed_ends.Fn()).status().code(),
            absl::StatusCode::kNotFound);
  auto back = r.Resume(id, a->started.resume_token(), "grpc", resumed_ends.Fn());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(back->started.resumed());
  EXPECT_EQ(back->started.session_id(), id);
  EXPECT_EQ(back->started.resume_token(), a->started.resume_token());
  EXPECT_EQ(back->started.venue_id(), "mall");
  EXPECT_EQ(back->started.map_version(), 3);
  EXPECT_NE(back->attachment, a->attachment);
  EXPECT_EQ(r.detached(), 0u);
  EXPECT_TRUE(ends.statuses.empty());  // detached before: nothing to end
}

TEST(SessionRegistry, ResumeTakesOverAnAttachedSessionAndIgnoresTheStaleStream) {
  SessionRegistry r(Options());
  Ends old_ends, new_ends;
  auto a = r.Add(GrpcEntry("mall", &old_ends));
  const std::string id = a->started.session_id();
  auto b = r.Resume(id, a->started.resume_token(), "grpc", new_ends.Fn());
  ASSERT_TRUE(b.ok());
  ASSERT_EQ(old_ends.statuses.size(), 1u);
  EXPECT_EQ(old_ends.statuses[0].code(), absl::StatusCode::kAborted);

  // The old stream's OnDone comes later: it must neither detach nor remove the session.
  r.Detach(id, a->attachment);
  r.Remove(id, a->attachment);
  EXPECT_EQ(r.size(), 1u);
  EXPECT_EQ(r.detached(), 0u);
  r.TerminateAll(absl::UnavailableError("bye"));
  ASSERT_EQ(new_ends.statuses.size(), 1u);
  EXPECT_EQ(new_ends.statuses[0].code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(old_ends.statuses.size(), 1u);
}

TEST(SessionRegistry, ClearDropsEverySessionWithoutEndingStreams) {
  SessionRegistry r(Options(10, 300));
  Ends ends;
  auto a = r.Add(GrpcEntry("mall", &ends));
  auto b = r.Add(GrpcEntry("mall", &ends));
  ASSERT_TRUE(a.ok() && b.ok());
  r.Detach(b->started.session_id(), b->attachment);
  EXPECT_EQ(r.Clear(), 2);
  EXPECT_EQ(r.size(), 0u);
  EXPECT_TRUE(ends.statuses.empty()) << "Clear ends no stream (TerminateAll does)";
  EXPECT_EQ(r.Resume(a->started.session_id(), a->started.resume_token(), "grpc", ends.Fn())
                .status()
                .code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(r.Clear(), 0);
}

TEST(SessionRegistry, SweepExpiresDetachedSessionsAfterTheIdleTimeout) {
  SessionRegistry r(Options(10, 300));
  Ends ends;
  const auto t0 = SessionRegistry::Clock::now();
  auto a = r.Add(GrpcEntry("mall", &ends), t0);
  auto b = r.Add(GrpcEntry("mall", &ends), t0);
  r.Detach(a->started.session_id(), a->attachment, t0 + seconds(10));
  EXPECT_EQ(r.Sweep(t0 + seconds(309)), 0);
  EXPECT_EQ(r.size(), 2u);
  EXPECT_EQ(r.Sweep(t0 + seconds(311)), 1);
  EXPECT_EQ(r.size(), 1u);
  EXPECT_EQ(r.List()[0].id, b->started.session_id());
  Ends late;
  EXPECT_EQ(r.Resume(a->started.session_id(), a->started.resume_token(), "grpc", late.Fn())
                .status()
                .code(),
            absl::StatusCode::kNotFound);
  EXPECT_TRUE(ends.statuses.empty());  // b has no engine here, so it is never idle-ended
}

TEST(SessionRegistry, MaxDurationEndsAttachedAndDropsDetachedSessions) {
  SessionRegistry r(Options(10, 3600, 60));
  Ends ends;
  const auto t0 = SessionRegistry::Clock::now();
  auto a = r.Add(GrpcEntry("mall", &ends), t0);
  auto b = r.Add(GrpcEntry("mall", &ends), t0);
  r.Detach(b->started.session_id(), b->attachment, t0 + seconds(1));
  EXPECT_EQ(r.Sweep(t0 + seconds(59)), 0);
  EXPECT_EQ(r.Sweep(t0 + seconds(61)), 2);
  ASSERT_EQ(ends.statuses.size(), 1u);
  EXPECT_EQ(ends.statuses[0].code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(r.size(), 1u);  // a stays until its stream's OnDone removes it
  r.Remove(a->started.session_id(), a->attachment);
  EXPECT_EQ(r.size(), 0u);
}

TEST(SessionRegistry, TerminateVenueEndsOnlyThatVenue) {
  SessionRegistry r(Options());
  Ends mall, other;
  auto a = r.Add(GrpcEntry("mall", &mall));
  auto d = r.Add(GrpcEntry("mall", &mall));
  r.Detach(d->started.session_id(), d->attachment);
  ASSERT_TRUE(r.Add(GrpcEntry("station", &other)).ok());
  EXPECT_EQ(r.TerminateVenue("mall", absl::FailedPreconditionError("deleted")), 2);
  EXPECT_EQ(mall.statuses.size(), 1u);  // the detached one is dropped without a stream to end
  EXPECT_TRUE(other.statuses.empty());
  EXPECT_EQ(r.size(), 2u);
  EXPECT_EQ(r.CountForVenue("station"), 1);
}

}  // namespace
}  // namespace xins::server
