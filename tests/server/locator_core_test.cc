// LocatorCore, the logic behind Locator.Track's start and Locate and their HTTP mirror, on a
// real SQLite file with no server and no socket.
#include "xins/server/locator_core.h"

#include <filesystem>
#include <memory>
#include <string>

#include <boost/asio/thread_pool.hpp>

#include "gtest/gtest.h"
#include "xins/server/admin_core.h"
#include "xins/server/metrics.h"
#include "test_store.h"

namespace xins::server {
namespace {

class LocatorCoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    store_ = test::OpenTestStore("locator_core_test", &dir_);
    ASSERT_NE(store_, nullptr);
    DeclareServerMetrics(&metrics_, "test");
    cache_ = std::make_unique<mapstore::VenueCache>(store_.get(), mapstore::SnapshotOptions());
    admin_ = std::make_unique<AdminCore>(store_.get(), &sessions_, cache_.get());
    lanes_ = std::make_unique<SessionLanes>(&pool_, 1);
    core_ = std::make_unique<LocatorCore>(
        store_.get(),
        [cache = cache_.get()](const std::string& id, int64_t version) {
          return cache->Get(id, version);
        },
        &metrics_, lanes_.get());
  }
  void TearDown() override {
    lanes_.reset();
    pool_.join();
  }

  void CreateVenue(const std::string& id, bool publish) {
    ASSERT_TRUE(test::CreateVenue(admin_.get(), id, publish).ok());
  }
  static v1::TrackStart Start(const std::string& venue) {
    v1::TrackStart start;
    start.set_venue_id(venue);
    start.set_device_id("phone-1");
    start.mutable_options()->set_mode(v1::TRACK_MODE_PDR_ONLY);
    v1::Estimate* p = start.mutable_options()->mutable_initial_position();
    p->set_floor("F1");
    p->set_x_m(5);
    p->set_y_m(5);
    p->set_uncertainty_m(1);
    return start;
  }

  std::string dir_;
  std::unique_ptr<mapstore::Store> store_;
  MetricsRegistry metrics_;
  SessionRegistry sessions_{RegistryOptions()};
  std::unique_ptr<mapstore::VenueCache> cache_;
  std::unique_ptr<AdminCore> admin_;
  boost::asio::thread_pool pool_{2};
  std::unique_ptr<SessionLanes> lanes_;
  std::unique_ptr<LocatorCore> core_;
};

TEST_F(LocatorCoreTest, AStartNeedsAKnownPublishedVenueAndADevice) {
  EXPECT_EQ(core_->StartSession(Start("nowhere")).status().code(), absl::StatusCode::kNotFound);
  CreateVenue("draft", /*publish=*/false);
  EXPECT_EQ(core_->StartSession(Start("draft")).status().code(),
            absl::StatusCode::kFailedPrecondition);
  CreateVenue("mall", /*publish=*/true);
  v1::TrackStart no_device = Start("mall");
  no_device.clear_device_id();
  EXPECT_EQ(core_->StartSession(no_device).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(LocatorCoreTest, AStartPinsThePublishedVersion) {
  CreateVenue("mall", /*publish=*/true);
  auto started = core_->StartSession(Start("mall"));
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(started->started.venue_id(), "mall");
  EXPECT_EQ(started->started.map_version(), 1);
  EXPECT_EQ(started->started.mode(), v1::TRACK_MODE_PDR_ONLY);
  ASSERT_NE(started->session, nullptr);
  EXPECT_EQ(started->session->venue->version(), 1);
}

TEST_F(LocatorCoreTest, LocateWithoutASurveyIsRefusedWithAReason) {
  CreateVenue("mall", /*publish=*/true);
  v1::LocateRequest req;
  req.set_venue_id("mall");
  v1::WifiAp* ap = req.mutable_wifi()->add_aps();
  ap->set_bssid("aa:bb:cc:dd:ee:01");
  ap->set_rssi_dbm(-60);
  const absl::Status st = core_->Locate(req).status();
  EXPECT_FALSE(st.ok());
  EXPECT_FALSE(st.message().empty());
}

}  // namespace
}  // namespace xins::server
