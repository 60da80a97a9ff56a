// HttpSessions (the HTTP JSON session API's sessions) on a real SQLite store
// and worker pool: tokens, idle expiry, ends forced through the registry, and
// cleanup.
#include "xins/server/http_sessions.h"

#include <gtest/gtest.h>

#include <boost/asio/thread_pool.hpp>
#include <atomic>
#include <filesystem>
#include <future>
#include <thread>

#include "xins/mapstore/snapshot.h"
#include "xins/server/admin_core.h"
#include "test_store.h"

namespace xins::server {
namespace {

class HttpSessionsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    store_ = test::OpenTestStore("http_sessions_test", &dir_);
    ASSERT_NE(store_, nullptr);
    DeclareServerMetrics(&metrics_, "test");
    AdminCore admin(store_.get(), &registry_);
    ASSERT_TRUE(test::CreateVenue(&admin, "mall", /*publish=*/true).ok());
    cache_ = std::make_unique<mapstore::VenueCache>(store_.get(), mapstore::SnapshotOptions());
    core_ = std::make_unique<LocatorCore>(
        store_.get(),
        [this](const std::string& id, int64_t version) { return cache_->Get(id, version); },
        &metrics_, &lanes_);
    HttpSessions::Options options;
    options.idle_timeout = std::chrono::seconds(300);
    options.start_timeout = std::chrono::seconds(600);  // the tests of idle sessions send none
    sessions_ = std::make_unique<HttpSessions>(core_.get(), &registry_, &limits_, options);
  }

  void TearDown() override {
    lanes_.Drain();
    pool_.join();
    sessions_.reset();
  }

  absl::StatusOr<v1::TrackStarted> Start(const std::string& venue = "mall",
                                          const Caller& caller = {},
                                          const std::string& device = "device-1") {
    v1::TrackStart start;
    start.set_venue_id(venue);
    start.set_device_id(device);
    start.set_device_model("Unit Phone");
    std::promise<absl::StatusOr<v1::TrackStarted>> done;
    sessions_->Start(start, caller,
                     [&](absl::StatusOr<v1::TrackStarted> s) { done.set_value(s); });
    return done.get_future().get();
  }

  absl::Status Batch(const std::string& id, const std::string& authorization, uint64_t seq) {
    v1::SensorBatch batch;
    batch.set_seq(seq);
    std::promise<absl::Status> done;
    sessions_->Batch(id, authorization, batch,
                     [&](absl::StatusOr<BatchResult> r) { done.set_value(r.status()); });
    return done.get_future().get();
  }

  absl::Status End(const std::string& id, const std::string& authorization) {
    std::promise<absl::Status> done;
    sessions_->End(id, authorization,
                   [&](absl::StatusOr<v1::TrackSmoothed> st) { done.set_value(st.status()); });
    return done.get_future().get();
  }

  std::string dir_;
  std::unique_ptr<mapstore::Store> store_;
  MetricsRegistry metrics_;
  SessionRegistry registry_;
  PeerLimits limits_;
  boost::asio::thread_pool pool_{2};
  SessionLanes lanes_{&pool_, 1};
  std::unique_ptr<mapstore::VenueCache> cache_;
  std::unique_ptr<LocatorCore> core_;
  std::unique_ptr<HttpSessions> sessions_;
};

TEST_F(HttpSessionsTest, DeletingAVenueReleasesItsSnapshot) {
  // The serving snapshot of a venue is held until the venue is deleted through the admin API.
  std::weak_ptr<const engine::Venue> snapshot;
  {
    auto got = cache_->Get("mall", 1);
    ASSERT_TRUE(got.ok()) << got.status();
    snapshot = *got;
  }
  EXPECT_FALSE(snapshot.expired());
  AdminCore admin(store_.get(), &registry_, cache_.get());
  v1::DeleteVenueRequest del;
  del.set_venue_id("mall");
  ASSERT_TRUE(admin.DeleteVenue(del).ok());
  EXPECT_TRUE(snapshot.expired());
  EXPECT_EQ(cache_->live(), 0u);
}

TEST_F(HttpSessionsTest, PublishingBuildsTheNewVersionsSnapshot) {
  AdminCore admin(store_.get(), &registry_, cache_.get());
  EXPECT_EQ(cache_->live(), 0u);
  v1::PublishRequest publish;
  publish.set_venue_id("mall");
  auto v2 = admin.Publish(publish);
  ASSERT_TRUE(v2.ok()) << v2.status();
  EXPECT_EQ(v2->version(), 2);
  EXPECT_EQ(cache_->live(), 1u);  // held, before any session asked for it
  auto started = Start();
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(started->map_version(), 2);
  EXPECT_EQ(cache_->live(), 1u);  // the same snapshot
}

TEST_F(HttpSessionsTest, StartRegistersAnHttpSessionWithItsOwnToken) {
  auto started = Start();
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(started->session_id().size(), 32u);
  EXPECT_EQ(started->resume_token().size(), 32u);
  EXPECT_EQ(started->map_version(), 1);
  auto listed = registry_.List();
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0].id, started->session_id());
  EXPECT_EQ(listed[0].transport, "http");
  ASSERT_NE(listed[0].session, nullptr);
  EXPECT_EQ(listed[0].session->device_model, "Unit Phone");

  const std::string& id = started->session_id();
  EXPECT_TRUE(Batch(id, "Bearer " + started->resume_token(), 1).ok());
  EXPECT_TRUE(Batch(id, "bearer  " + started->resume_token() + " ", 2).ok());
  EXPECT_EQ(Batch(id, "", 3).code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Batch(id, "Bearer " + std::string(32, '0'), 3).code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Batch(id, started->resume_token(), 3).code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Batch("no-such-id", "Bearer " + started->resume_token(), 3).code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(Start("nowhere").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(HttpSessionsTest, IdleSessionsAreDroppedAfterTheTimeout) {
  auto a = Start();
  auto b = Start();
  ASSERT_TRUE(a.ok() && b.ok());
  const auto now = HttpSessions::Clock::now();
  EXPECT_EQ(sessions_->Sweep(now + std::chrono::seconds(299)), 0);
  EXPECT_EQ(sessions_->size(), 2u);
  EXPECT_EQ(sessions_->Sweep(now + std::chrono::seconds(301)), 2);
  EXPECT_EQ(sessions_->size(), 0u);
  EXPECT_EQ(registry_.size(), 0u);
  EXPECT_EQ(Batch(a->session_id(), "Bearer " + a->resume_token(), 1).code(),
            absl::StatusCode::kNotFound);
}

// A session that sends no batch within the start timeout ends, as a Track stream without a
// start does: it cost its caller nothing and held a session.
TEST_F(HttpSessionsTest, ASessionWithoutABatchEndsAfterTheStartTimeout) {
  HttpSessions::Options options;
  options.start_timeout = std::chrono::seconds(10);
  sessions_ = std::make_unique<HttpSessions>(core_.get(), &registry_, &limits_, options);
  auto idle = Start();
  auto used = Start();
  ASSERT_TRUE(idle.ok() && used.ok());
  ASSERT_TRUE(Batch(used->session_id(), "Bearer " + used->resume_token(), 1).ok());
  const auto now = HttpSessions::Clock::now();
  EXPECT_EQ(sessions_->Sweep(now + std::chrono::seconds(9)), 0);
  EXPECT_EQ(sessions_->Sweep(now + std::chrono::seconds(11)), 1);
  const absl::Status gone = Batch(idle->session_id(), "Bearer " + idle->resume_token(), 1);
  EXPECT_EQ(gone.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(gone.message().find("no batch within 10 s"), std::string::npos) << gone;
  EXPECT_TRUE(Batch(used->session_id(), "Bearer " + used->resume_token(), 2).ok());
}

// A caller's quotas hold whatever device ids it sends; other callers are not held up.
TEST_F(HttpSessionsTest, StartsCountAgainstTheCallersQuotas) {
  Caller flood{"addr:192.0.2.1", {}, ""};
  flood.quota.sessions_per_peer = 2;
  flood.quota.session_starts_per_min = 3;
  ASSERT_TRUE(Start("mall", flood, "d1").ok());
  auto second = Start("mall", flood, "d2");
  ASSERT_TRUE(second.ok());
  auto third = Start("mall", flood, "d3");
  EXPECT_EQ(third.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(third.status().message().find("--max-sessions-per-peer"), std::string::npos);
  ASSERT_TRUE(End(second->session_id(), "Bearer " + second->resume_token()).ok());
  auto d4 = Start("mall", flood, "d4");  // the third start of the minute
  ASSERT_TRUE(d4.ok());
  ASSERT_TRUE(End(d4->session_id(), "Bearer " + d4->resume_token()).ok());
  auto fourth = Start("mall", flood, "d5");
  EXPECT_EQ(fourth.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(fourth.status().message().find("--session-starts-per-peer-per-min"),
            std::string::npos);
  EXPECT_TRUE(RetryAfter(fourth.status()).has_value());
  EXPECT_TRUE(Start("mall", Caller{"addr:192.0.2.2", flood.quota, ""}, "d6").ok());
}

TEST_F(HttpSessionsTest, UseKeepsASessionAlive) {
  auto a = Start();
  ASSERT_TRUE(a.ok());
  auto b = Start();
  ASSERT_TRUE(b.ok());
  const auto started = HttpSessions::Clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  ASSERT_TRUE(Batch(a->session_id(), "Bearer " + a->resume_token(), 1).ok());
  // 300.3 s after the start: b (unused) is idle, a (used 0.6 s after the start)
  // is not.
  EXPECT_EQ(sessions_->Sweep(started + std::chrono::milliseconds(300300)), 1);
  EXPECT_EQ(sessions_->size(), 1u);
  EXPECT_TRUE(Batch(a->session_id(), "Bearer " + a->resume_token(), 2).ok());
  EXPECT_EQ(Batch(b->session_id(), "Bearer " + b->resume_token(), 1).code(),
            absl::StatusCode::kNotFound);
}

TEST_F(HttpSessionsTest, OfRacingDeletesExactlyOneEndsTheSession) {
  // Four clients DELETE each session at once: one gets OK, the others NOT_FOUND, never two OKs.
  for (int round = 0; round < 16; ++round) {
    auto s = Start();
    ASSERT_TRUE(s.ok()) << s.status();
    const std::string auth = "Bearer " + s->resume_token();
    std::atomic<bool> go{false};
    std::vector<absl::Status> results(4);
    std::vector<std::thread> clients;
    for (size_t c = 0; c < results.size(); ++c) {
      clients.emplace_back([&, c] {
        while (!go.load()) std::this_thread::yield();
        results[c] = End(s->session_id(), auth);
      });
    }
    go = true;
    for (auto& c : clients) c.join();
    int ok = 0;
    for (const absl::Status& st : results) {
      if (st.ok()) {
        ++ok;
      } else {
        EXPECT_EQ(st.code(), absl::StatusCode::kNotFound) << st;
      }
    }
    EXPECT_EQ(ok, 1) << "round " << round;
  }
  EXPECT_EQ(sessions_->size(), 0u);
}

TEST_F(HttpSessionsTest, EndAndForcedTerminationRemoveTheSession) {
  auto a = Start();
  auto b = Start();
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(End(a->session_id(), "Bearer wrong-token-000000000000").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(End(a->session_id(), "Bearer " + a->resume_token()).ok());
  EXPECT_EQ(End(a->session_id(), "Bearer " + a->resume_token()).code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(registry_.size(), 1u);

  EXPECT_EQ(registry_.TerminateVenue("mall", absl::UnavailableError("venue 'mall' was deleted")),
            1);
  absl::Status st = Batch(b->session_id(), "Bearer " + b->resume_token(), 1);
  EXPECT_EQ(st.code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(st.message(), "venue 'mall' was deleted");
  EXPECT_EQ(registry_.size(), 0u);
  EXPECT_EQ(Batch(b->session_id(), "Bearer " + b->resume_token(), 2).code(),
            absl::StatusCode::kNotFound);
}

TEST_F(HttpSessionsTest, DestroyingUnregistersTheOpenSessions) {
  ASSERT_TRUE(Start().ok());
  ASSERT_TRUE(Start().ok());
  EXPECT_EQ(registry_.size(), 2u);
  pool_.join();
  sessions_.reset();
  EXPECT_EQ(registry_.size(), 0u);
}

}  // namespace
}  // namespace xins::server
