// AdminCore, the logic behind MapAdmin and its HTTP mirror, on a real SQLite file with no
// server and no socket: status codes, a publish's snapshot, and that a failed step leaves the
// published version serving.
#include "xins/server/admin_core.h"

#include <filesystem>
#include <memory>
#include <string>

#include "gtest/gtest.h"
#include "test_store.h"

namespace xins::server {
namespace {

// A 20 m x 20 m floor with a 4 m x 4 m shop inside.
constexpr char kSquareFloor[] = R"({"type":"FeatureCollection","features":[
  {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
   "coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}},
  {"type":"Feature","properties":{"type":"shop"},"geometry":{"type":"Polygon",
   "coordinates":[[[0.00008,0.00008],[0.00012,0.00008],[0.00012,0.00012],
                   [0.00008,0.00012],[0.00008,0.00008]]]}}]})";

class AdminCoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    store_ = test::OpenTestStore("admin_core_test", &dir_);
    ASSERT_NE(store_, nullptr);
    cache_ = std::make_unique<mapstore::VenueCache>(store_.get(), mapstore::SnapshotOptions());
    core_ = std::make_unique<AdminCore>(store_.get(), &sessions_, cache_.get());
  }

  absl::Status CreateVenue(const std::string& id) {
    v1::CreateVenueRequest req;
    req.mutable_venue()->set_id(id);
    req.mutable_venue()->set_name("Venue " + id);
    return core_->CreateVenue(req).status();
  }
  absl::Status PutFloor(const std::string& venue, const std::string& geojson) {
    return test::PutFloor(core_.get(), venue, geojson);
  }
  absl::StatusOr<v1::MapVersion> Publish(const std::string& venue) {
    v1::PublishRequest req;
    req.set_venue_id(venue);
    return core_->Publish(req);
  }
  int64_t PublishedVersion(const std::string& venue) {
    v1::GetVenueRequest req;
    req.set_venue_id(venue);
    auto v = core_->GetVenue(req);
    EXPECT_TRUE(v.ok()) << v.status();
    return v.ok() ? v->published_version() : -1;
  }

  std::string dir_;
  std::unique_ptr<mapstore::Store> store_;
  SessionRegistry sessions_{RegistryOptions()};
  std::unique_ptr<mapstore::VenueCache> cache_;
  std::unique_ptr<AdminCore> core_;
};

TEST_F(AdminCoreTest, BadIdsUnknownVenuesAndDuplicatesGetTheirCodes) {
  EXPECT_EQ(CreateVenue("Not An Id!").code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(CreateVenue("mall").ok());
  EXPECT_EQ(CreateVenue("mall").code(), absl::StatusCode::kAlreadyExists);
  v1::GetVenueRequest get;
  get.set_venue_id("nowhere");
  EXPECT_EQ(core_->GetVenue(get).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(AdminCoreTest, APublishNeedsAFloorAndBuildsItsSnapshot) {
  ASSERT_TRUE(CreateVenue("mall").ok());
  EXPECT_EQ(Publish("mall").status().code(), absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(PutFloor("mall", kSquareFloor).ok());
  auto version = Publish("mall");
  ASSERT_TRUE(version.ok()) << version.status();
  EXPECT_EQ(version->version(), 1);
  EXPECT_EQ(PublishedVersion("mall"), 1);
  auto snapshot = cache_->Get("mall", 1);
  ASSERT_TRUE(snapshot.ok()) << snapshot.status();
  ASSERT_EQ((*snapshot)->floors().size(), 1u);
  EXPECT_GT((*snapshot)->floors()[0].plan.walkable_area_m2(), 300.0);
}

TEST_F(AdminCoreTest, ABrokenFloorLeavesThePublishedVersionServing) {
  ASSERT_TRUE(CreateVenue("mall").ok());
  ASSERT_TRUE(PutFloor("mall", kSquareFloor).ok());
  ASSERT_TRUE(Publish("mall").ok());
  const absl::Status broken = PutFloor("mall", R"({"type":"FeatureCollection","features":[)");
  EXPECT_EQ(broken.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(PublishedVersion("mall"), 1);
  v1::GetFloorRequest get;
  get.set_venue_id("mall");
  get.set_floor("F1");
  get.set_version(1);
  auto floor = core_->GetFloor(get);
  ASSERT_TRUE(floor.ok()) << floor.status();
  EXPECT_EQ(floor->geojson(), kSquareFloor);
}

}  // namespace
}  // namespace xins::server
