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

namespace xins::server {
namespace {

constexpr char kSquareFloor[] = R"({"type":"FeatureCollection","features":[
  {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
   "coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}}]})";

class LocatorCoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/locator_core_test_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    auto store = mapstore::Store::Open(dir_ + "/xins.db");
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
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
    v1::CreateVenueRequest create;
    create.mutable_venue()->set_id(id);
    create.mutable_venue()->set_name(id);
    ASSERT_TRUE(admin_->CreateVenue(create).ok());
    if (!publish) return;
    v1::PutFloorRequest put;
    put.mutable_floor()->set_venue_id(id);
    put.mutable_floor()->set_name("F1");
    put.mutable_floor()->set_geojson(kSquareFloor);
    put.mutable_floor()->mutable_extent()->set_width_m(20);
    put.mutable_floor()->mutable_extent()->set_height_m(20);
    ASSERT_TRUE(admin_->PutFloor(put).ok());
    v1::PublishRequest publish_req;
    publish_req.set_venue_id(id);
    ASSERT_TRUE(admin_->Publish(publish_req).ok());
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
