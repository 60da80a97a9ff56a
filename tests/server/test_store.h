// What the socket-free server tests share: a store of their own in a fresh directory, and a
// venue published on it.
#ifndef XINS_TESTS_SERVER_TEST_STORE_H_
#define XINS_TESTS_SERVER_TEST_STORE_H_

#include <filesystem>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "absl/status/status.h"
#include "xins/mapstore/store.h"
#include "xins/server/admin_core.h"

namespace xins::server::test {

// A 20 m x 20 m floor outline (a lon/lat square mapped onto the extent).
inline constexpr char kSquareFloor[] = R"({"type":"FeatureCollection","features":[
  {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
   "coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}}]})";

// A fresh directory named after the running test (*dir) and a store opened in it; null, with
// a test failure, when the store does not open.
inline std::unique_ptr<mapstore::Store> OpenTestStore(const std::string& prefix,
                                                      std::string* dir) {
  *dir = ::testing::TempDir() + "/" + prefix + "_" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name();
  std::filesystem::remove_all(*dir);
  std::filesystem::create_directories(*dir);
  auto store = mapstore::Store::Open(*dir + "/xins.db");
  EXPECT_TRUE(store.ok()) << store.status();
  return store.ok() ? *std::move(store) : nullptr;
}

// Floor F1 of venue `id` from `geojson` on a 20 m x 20 m extent.
inline absl::Status PutFloor(AdminCore* admin, const std::string& id, const std::string& geojson) {
  v1::PutFloorRequest put;
  put.mutable_floor()->set_venue_id(id);
  put.mutable_floor()->set_name("F1");
  put.mutable_floor()->set_geojson(geojson);
  put.mutable_floor()->mutable_extent()->set_width_m(20);
  put.mutable_floor()->mutable_extent()->set_height_m(20);
  return admin->PutFloor(put).status();
}

// Venue `id` and, with `publish`, its floor F1 (kSquareFloor) published as version 1.
inline absl::Status CreateVenue(AdminCore* admin, const std::string& id, bool publish) {
  v1::CreateVenueRequest create;
  create.mutable_venue()->set_id(id);
  create.mutable_venue()->set_name("Venue " + id);
  if (absl::Status st = admin->CreateVenue(create).status(); !st.ok() || !publish) return st;
  if (absl::Status st = PutFloor(admin, id, kSquareFloor); !st.ok()) return st;
  v1::PublishRequest req;
  req.set_venue_id(id);
  return admin->Publish(req).status();
}

}  // namespace xins::server::test

#endif  // XINS_TESTS_SERVER_TEST_STORE_H_
