// Tests of the map content of xins::mapstore::Store (store_maps.cc): the
// draft's floors, landmarks and fingerprints, Publish with a model builder,
// LoadVersion, device state, and reads that do not wait for a Publish. Real
// SQLite files in a fresh temporary directory per test.
#include <sqlite3.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "xins/engine/map/places.h"
#include "xins/engine/x/wifi_locate.h"
#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"

namespace xins::mapstore {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

// A raw sqlite3 connection, independent of the Store, to inspect and damage
// files.
class RawDb {
 public:
  explicit RawDb(const std::string& path) {
    int rc =
        sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE, nullptr);
    EXPECT_EQ(rc, SQLITE_OK) << path;
  }
  ~RawDb() { sqlite3_close(db_); }

  int Exec(const std::string& sql) {
    char* error = nullptr;
    int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &error);
    if (error != nullptr) {
      last_error_ = error;
      sqlite3_free(error);
    }
    return rc;
  }

  // The first column of the first row as text, or "<no row>" / "<error: ...>".
  std::string QueryText(const std::string& sql) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &stmt, nullptr) != SQLITE_OK) {
      return absl::StrCat("<error: ", sqlite3_errmsg(db_), ">");
    }
    std::string result;
    int rc = sqlite3_step(stmt);
    if (rc == SQLITE_ROW) {
      const unsigned char* text = sqlite3_column_text(stmt, 0);
      result = text != nullptr ? reinterpret_cast<const char*>(text) : "NULL";
    } else if (rc == SQLITE_DONE) {
      result = "<no row>";
    } else {
      result = absl::StrCat("<error: ", sqlite3_errmsg(db_), ">");
    }
    sqlite3_finalize(stmt);
    return result;
  }

  const std::string& last_error() const { return last_error_; }

 private:
  sqlite3* db_ = nullptr;
  std::string last_error_;
};

constexpr char kGeojson[] = "{\"type\":\"FeatureCollection\",\"features\":[]}";

FloorRecord MakeFloor(std::string name, int ordinal, double width = 50,
                      double height = 30) {
  FloorRecord floor;
  floor.venue_id = "mall";
  floor.name = std::move(name);
  floor.ordinal = ordinal;
  floor.geojson = absl::StrCat(kGeojson, " ", floor.name);
  floor.width_m = width;
  floor.height_m = height;
  floor.wall_segments = 100 + ordinal;
  floor.walkable_area_m2 = 700.5;
  return floor;
}

engine::WifiEntry Entry(engine::ApId id, float rssi, int32_t frequency = 2437,
                        int32_t age = 0) {
  engine::WifiEntry entry;
  entry.id = id;
  entry.rssi_dbm = rssi;
  entry.frequency_mhz = frequency;
  entry.age_ms = age;
  return entry;
}

FingerprintRecord MakeFingerprint(std::string floor, double x, double y,
                                  int entries = 3) {
  FingerprintRecord fp;
  fp.floor = std::move(floor);
  fp.x_m = x;
  fp.y_m = y;
  fp.sigma_m = 0.5;
  fp.t_us = 1000000 + (std::isfinite(x) ? static_cast<int64_t>(x * 1000) : 0);
  for (int i = 0; i < entries; ++i) {
    fp.entries.push_back(Entry(0xa0b0c0d00000 + i, -40.0f - i));
  }
  return fp;
}

LandmarkRecord MakeLandmark(std::string id, std::string floor, int kind = 3) {
  LandmarkRecord landmark;
  landmark.venue_id = "mall";
  landmark.id = std::move(id);
  landmark.floor = std::move(floor);
  landmark.kind = kind;
  landmark.geojson = "{\"type\":\"Polygon\",\"coordinates\":[]}";
  landmark.name = "Stairs A";
  return landmark;
}

std::vector<std::string> Names(const std::vector<FloorRecord>& floors) {
  std::vector<std::string> names;
  for (const FloorRecord& floor : floors) names.push_back(floor.name);
  return names;
}

bool SameEntries(const std::vector<engine::WifiEntry>& a,
                 const std::vector<engine::WifiEntry>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    // Bitwise for the float: -0.0f must come back as -0.0f.
    if (a[i].id != b[i].id ||
        std::signbit(a[i].rssi_dbm) != std::signbit(b[i].rssi_dbm) ||
        a[i].rssi_dbm != b[i].rssi_dbm ||
        a[i].frequency_mhz != b[i].frequency_mhz ||
        a[i].age_ms != b[i].age_ms) {
      return false;
    }
  }
  return true;
}

class StoreMapsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = ::testing::TempDir();
    if (pattern.empty() || pattern.back() != '/') pattern += '/';
    pattern += "xins_store_maps_test_XXXXXX";
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    ASSERT_NE(mkdtemp(buffer.data()), nullptr) << pattern;
    dir_ = buffer.data();
    path_ = dir_ + "/xins.db";
    StoreOptions options;
    options.now_unix_ms = [this] { return now_ms_.load(); };
    absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_, options);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
    Venue venue;
    venue.id = "mall";
    venue.name = "Mall";
    ASSERT_TRUE(store_->CreateVenue(venue).ok());
  }

  void TearDown() override {
    store_.reset();
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
      std::remove((path_ + suffix).c_str());
    }
    rmdir(dir_.c_str());
  }

  // Two floors, a landmark and fingerprints on both floors (3 + 2).
  void FillDraft() {
    ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
    ASSERT_TRUE(store_->PutFloor(MakeFloor("F2", 1)).ok());
    LandmarkRecord stairs = MakeLandmark("stairs-a", "F1");
    stairs.connects_floors = {"F1", "F2"};
    ASSERT_TRUE(store_->PutLandmark(stairs).ok());
    absl::StatusOr<int64_t> added = store_->AddFingerprints(
        "mall", "Pixel 7", "trace-1",
        {MakeFingerprint("F1", 1, 1), MakeFingerprint("F1", 2, 2),
         MakeFingerprint("F1", 3, 3), MakeFingerprint("F2", 4, 4),
         MakeFingerprint("F2", 5, 5)});
    ASSERT_TRUE(added.ok()) << added.status();
    ASSERT_EQ(*added, 5);
  }

  // Floor F1 with a real GeoJSON outline (about 22 m square), which snapshots import.
  void PutSquareFloor() {
    FloorRecord floor = MakeFloor("F1", 0, 20, 20);
    floor.geojson = R"({"type":"FeatureCollection","features":[
      {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
       "coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}}]})";
    ASSERT_TRUE(store_->PutFloor(floor).ok());
  }

  std::string Count(const std::string& table, const std::string& where = "") {
    RawDb raw(path_);
    return raw.QueryText(absl::StrCat("SELECT count(*) FROM ", table,
                                      where.empty() ? "" : " WHERE ", where));
  }

  std::string dir_;
  std::string path_;
  std::atomic<int64_t> now_ms_{1700000000000};
  std::unique_ptr<Store> store_;
};

TEST_F(StoreMapsTest, FloorCrudAndOrder) {
  now_ms_ = 1000;
  absl::StatusOr<FloorRecord> put = store_->PutFloor(MakeFloor("F2", 1));
  ASSERT_TRUE(put.ok()) << put.status();
  EXPECT_EQ(put->updated_unix_ms, 1000);
  EXPECT_EQ(put->fingerprints, 0);
  ASSERT_TRUE(store_->PutFloor(MakeFloor("B1", -1)).ok());
  ASSERT_TRUE(store_->PutFloor(MakeFloor("LG", 0)).ok());
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());

  absl::StatusOr<std::vector<FloorRecord>> floors = store_->ListFloors("mall");
  ASSERT_TRUE(floors.ok()) << floors.status();
  // By ordinal, then name.
  EXPECT_THAT(Names(*floors), ElementsAre("B1", "F1", "LG", "F2"));

  absl::StatusOr<FloorRecord> got = store_->GetFloor("mall", "F2");
  ASSERT_TRUE(got.ok()) << got.status();
  FloorRecord expected = MakeFloor("F2", 1);
  EXPECT_EQ(got->venue_id, "mall");
  EXPECT_EQ(got->name, "F2");
  EXPECT_EQ(got->ordinal, 1);
  EXPECT_EQ(got->geojson, expected.geojson);
  EXPECT_EQ(got->width_m, 50);
  EXPECT_EQ(got->height_m, 30);
  EXPECT_EQ(got->wall_segments, 101);
  EXPECT_EQ(got->walkable_area_m2, 700.5);
  EXPECT_EQ(got->updated_unix_ms, 1000);

  // Replacing keeps the floor's fingerprints.
  ASSERT_TRUE(
      store_->AddFingerprints("mall", "m", "s", {MakeFingerprint("F2", 1, 1)})
          .ok());
  now_ms_ = 2000;
  FloorRecord replacement = MakeFloor("F2", 5, 80, 60);
  replacement.geojson = "{\"type\":\"FeatureCollection\",\"features\":[1]}";
  absl::StatusOr<FloorRecord> replaced = store_->PutFloor(replacement);
  ASSERT_TRUE(replaced.ok()) << replaced.status();
  EXPECT_EQ(replaced->ordinal, 5);
  EXPECT_EQ(replaced->width_m, 80);
  EXPECT_EQ(replaced->updated_unix_ms, 2000);
  EXPECT_EQ(replaced->fingerprints, 1);
  got = store_->GetFloor("mall", "F2");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->geojson, replacement.geojson);
  EXPECT_EQ(got->fingerprints, 1);
  floors = store_->ListFloors("mall");
  ASSERT_TRUE(floors.ok()) << floors.status();
  EXPECT_THAT(Names(*floors), ElementsAre("B1", "F1", "LG", "F2"));

  EXPECT_TRUE(store_->DeleteFloor("mall", "LG").ok());
  EXPECT_EQ(store_->DeleteFloor("mall", "LG").code(),
            absl::StatusCode::kNotFound);
  absl::StatusOr<FloorRecord> gone = store_->GetFloor("mall", "LG");
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(gone.status().message()), HasSubstr("'LG'"));
  floors = store_->ListFloors("mall");
  ASSERT_TRUE(floors.ok()) << floors.status();
  EXPECT_THAT(Names(*floors), ElementsAre("B1", "F1", "F2"));
}

TEST_F(StoreMapsTest, PutFloorValidation) {
  auto code = [&](const FloorRecord& floor) {
    return store_->PutFloor(floor).status().code();
  };
  FloorRecord unknown_venue = MakeFloor("F1", 0);
  unknown_venue.venue_id = "nope";
  EXPECT_EQ(code(unknown_venue), absl::StatusCode::kNotFound);
  FloorRecord bad_venue = MakeFloor("F1", 0);
  bad_venue.venue_id = "Bad/Id";
  EXPECT_EQ(code(bad_venue), absl::StatusCode::kInvalidArgument);

  for (const std::string& name :
       {std::string(""), std::string(33, 'F'), std::string("F 1"),
        std::string("F/1"), std::string("F.1"), std::string("F,1"),
        std::string("caf\xc3\xa9"),
        std::string("F\0"
                    "1",
                    3)}) {
    SCOPED_TRACE(name);
    absl::StatusOr<FloorRecord> put = store_->PutFloor(MakeFloor(name, 0));
    EXPECT_EQ(put.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(put.status().message()),
                HasSubstr("[A-Za-z0-9_-]"));
  }
  FloorRecord floor = MakeFloor("F1", 0);
  floor.geojson = "";
  EXPECT_EQ(code(floor), absl::StatusCode::kInvalidArgument);
  floor.geojson = std::string("{\0}", 3);
  EXPECT_EQ(code(floor), absl::StatusCode::kInvalidArgument);
  floor.geojson = std::string(kMaxFloorGeojsonBytes + 1, ' ');
  absl::StatusOr<FloorRecord> huge = store_->PutFloor(floor);
  EXPECT_EQ(huge.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(huge.status().message()), HasSubstr("limit"));

  const double kNan = std::numeric_limits<double>::quiet_NaN();
  const double kInf = std::numeric_limits<double>::infinity();
  for (double bad : {kNan, kInf, -1.0}) {
    SCOPED_TRACE(bad);
    floor = MakeFloor("F1", 0);
    floor.width_m = bad;
    EXPECT_EQ(code(floor), absl::StatusCode::kInvalidArgument);
    floor = MakeFloor("F1", 0);
    floor.height_m = bad;
    EXPECT_EQ(code(floor), absl::StatusCode::kInvalidArgument);
    floor = MakeFloor("F1", 0);
    floor.walkable_area_m2 = bad;
    EXPECT_EQ(code(floor), absl::StatusCode::kInvalidArgument);
  }
  floor = MakeFloor("F1", 0);
  floor.wall_segments = -1;
  EXPECT_EQ(code(floor), absl::StatusCode::kInvalidArgument);

  // Nothing of the above was stored; the boundary cases are accepted.
  absl::StatusOr<std::vector<FloorRecord>> floors = store_->ListFloors("mall");
  ASSERT_TRUE(floors.ok()) << floors.status();
  EXPECT_THAT(*floors, IsEmpty());
  EXPECT_TRUE(store_->PutFloor(MakeFloor(std::string(32, 'F'), 0)).ok());
  EXPECT_TRUE(store_->PutFloor(MakeFloor("a-B_9", 0, 0, 0)).ok());
}

TEST_F(StoreMapsTest, Landmarks) {
  LandmarkRecord stairs = MakeLandmark("stairs-a", "F1");
  absl::StatusOr<LandmarkRecord> missing_floor = store_->PutLandmark(stairs);
  EXPECT_EQ(missing_floor.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(missing_floor.status().message()), HasSubstr("F1"));

  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F2", 1)).ok());
  stairs.connects_floors = {"F1", "F2", "F3"};  // F3 need not exist yet.
  absl::StatusOr<LandmarkRecord> put = store_->PutLandmark(stairs);
  ASSERT_TRUE(put.ok()) << put.status();
  ASSERT_TRUE(store_->PutLandmark(MakeLandmark("door.1", "F2", 2)).ok());
  ASSERT_TRUE(store_->PutLandmark(MakeLandmark("a-junction", "F2", 1)).ok());

  absl::StatusOr<std::vector<LandmarkRecord>> all =
      store_->ListLandmarks("mall", "");
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_EQ(all->size(), 3u);
  EXPECT_EQ((*all)[0].id, "stairs-a");  // By floor, then id.
  EXPECT_EQ((*all)[0].venue_id, "mall");
  EXPECT_EQ((*all)[0].floor, "F1");
  EXPECT_EQ((*all)[0].kind, 3);
  EXPECT_EQ((*all)[0].geojson, stairs.geojson);
  EXPECT_EQ((*all)[0].name, "Stairs A");
  EXPECT_THAT((*all)[0].connects_floors, ElementsAre("F1", "F2", "F3"));
  EXPECT_EQ((*all)[1].id, "a-junction");
  EXPECT_EQ((*all)[2].id, "door.1");
  EXPECT_THAT((*all)[2].connects_floors, IsEmpty());

  absl::StatusOr<std::vector<LandmarkRecord>> f2 =
      store_->ListLandmarks("mall", "F2");
  ASSERT_TRUE(f2.ok()) << f2.status();
  EXPECT_EQ(f2->size(), 2u);
  EXPECT_EQ(store_->ListLandmarks("mall", "F9").status().code(),
            absl::StatusCode::kNotFound);

  // Replace: same id, other floor and kind.
  LandmarkRecord moved = MakeLandmark("stairs-a", "F2", 4);
  ASSERT_TRUE(store_->PutLandmark(moved).ok());
  f2 = store_->ListLandmarks("mall", "F2");
  ASSERT_TRUE(f2.ok()) << f2.status();
  EXPECT_EQ(f2->size(), 3u);
  absl::StatusOr<std::vector<LandmarkRecord>> f1 =
      store_->ListLandmarks("mall", "F1");
  ASSERT_TRUE(f1.ok()) << f1.status();
  EXPECT_THAT(*f1, IsEmpty());

  // Validation.
  EXPECT_EQ(store_->PutLandmark(MakeLandmark("x", "F1", 7)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->PutLandmark(MakeLandmark("x", "F1", -1)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->PutLandmark(MakeLandmark("", "F1")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->PutLandmark(MakeLandmark("a b", "F1")).status().code(),
            absl::StatusCode::kInvalidArgument);
  LandmarkRecord bad = MakeLandmark("x", "F1");
  bad.connects_floors = {"F1,F2"};
  EXPECT_EQ(store_->PutLandmark(bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  bad = MakeLandmark("x", "F1");
  bad.geojson = "";
  EXPECT_EQ(store_->PutLandmark(bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  bad = MakeLandmark("x", "F1");
  bad.name = "\xff";
  EXPECT_EQ(store_->PutLandmark(bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  all = store_->ListLandmarks("mall", "");
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->size(), 3u) << "no invalid landmark was stored";

  EXPECT_TRUE(store_->DeleteLandmark("mall", "door.1").ok());
  EXPECT_EQ(store_->DeleteLandmark("mall", "door.1").code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteLandmark("nope", "door.1").code(),
            absl::StatusCode::kNotFound);
  all = store_->ListLandmarks("mall", "");
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->size(), 2u);
}

TEST_F(StoreMapsTest, FingerprintEntriesRoundTrip) {
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
  FingerprintRecord fp = MakeFingerprint("F1", 12.25, 7.5, 0);
  fp.sigma_m = 1.75;
  fp.t_us = -5;
  fp.entries = {
      Entry(0x0102030405060708, -71.25f, 5180, 1500),
      Entry(0xffffffffffff, -0.0f, 0, 0),
      Entry(engine::BeaconId("e2c56db5-dffb-48d2-b060-d0f5a71096e0", 1, 2),
            -99.5f, 0, std::numeric_limits<int32_t>::max()),
      Entry(0, 0.0f, std::numeric_limits<int32_t>::max(), 7),
  };
  FingerprintRecord empty_scan = MakeFingerprint("F1", 1, 1, 0);
  ASSERT_TRUE(
      store_->AddFingerprints("mall", "Pixel 7", "t.txt", {fp, empty_scan})
          .ok());

  {
    RawDb raw(path_);
    // 1 format byte + 20 bytes per entry, little-endian id first.
    EXPECT_EQ(raw.QueryText("SELECT length(entries) FROM fingerprints "
                            "ORDER BY id LIMIT 1"),
              "81");
    EXPECT_EQ(raw.QueryText("SELECT hex(substr(entries, 1, 9)) FROM "
                            "fingerprints ORDER BY id LIMIT 1"),
              "010807060504030201");
    EXPECT_EQ(raw.QueryText("SELECT hex(entries) FROM fingerprints "
                            "ORDER BY id DESC LIMIT 1"),
              "01");
    EXPECT_EQ(raw.QueryText("SELECT device_model || '|' || source FROM "
                            "fingerprints LIMIT 1"),
              "Pixel 7|t.txt");
  }

  std::vector<FingerprintRecord> seen;
  ModelBuilder capture = [&](const MapContent& draft)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    seen = draft.fingerprints;
    return std::map<std::string, std::string>{};
  };
  ASSERT_TRUE(store_->Publish("mall", "", capture).ok());
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].floor, "F1");
  EXPECT_EQ(seen[0].x_m, 12.25);
  EXPECT_EQ(seen[0].y_m, 7.5);
  EXPECT_EQ(seen[0].sigma_m, 1.75);
  EXPECT_EQ(seen[0].t_us, -5);
  EXPECT_TRUE(SameEntries(seen[0].entries, fp.entries));
  EXPECT_TRUE(std::signbit(seen[0].entries[1].rssi_dbm));
  EXPECT_THAT(seen[1].entries, IsEmpty());
}

TEST_F(StoreMapsTest, FingerprintsAreAllOrNothing) {
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0, 50, 30)).ok());
  ASSERT_TRUE(store_->PutFloor(MakeFloor("open", 1, 0, 0)).ok());
  const double kNan = std::numeric_limits<double>::quiet_NaN();

  struct Case {
    const char* what;
    FingerprintRecord bad;
    const char* message;
  };
  std::vector<Case> cases;
  cases.push_back({"unknown floor", MakeFingerprint("F9", 1, 1), "no floor"});
  cases.push_back(
      {"bad floor name", MakeFingerprint("F 1", 1, 1), "invalid floor name"});
  cases.push_back({"NaN x", MakeFingerprint("F1", kNan, 1), "not finite"});
  cases.push_back(
      {"inf y",
       MakeFingerprint("F1", 1, std::numeric_limits<double>::infinity()),
       "not finite"});
  FingerprintRecord sigma = MakeFingerprint("F1", 1, 1);
  sigma.sigma_m = -1;
  cases.push_back({"negative sigma", sigma, "sigma_m"});
  cases.push_back(
      {"off the floor in x", MakeFingerprint("F1", 52.5, 1), "off the floor"});
  cases.push_back(
      {"off the floor in y", MakeFingerprint("F1", 1, -2.5), "off the floor"});
  FingerprintRecord rssi = MakeFingerprint("F1", 1, 1);
  rssi.entries[1].rssi_dbm = std::numeric_limits<float>::quiet_NaN();
  cases.push_back({"NaN rssi", rssi, "entry 1"});
  FingerprintRecord age = MakeFingerprint("F1", 1, 1);
  age.entries[0].age_ms = -1;
  cases.push_back({"negative age", age, "entry 0"});
  cases.push_back({"too many entries",
                   MakeFingerprint("F1", 1, 1, kMaxEntriesPerFingerprint + 1),
                   "limit"});

  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    std::vector<FingerprintRecord> batch;
    for (int i = 0; i < 10; ++i) batch.push_back(MakeFingerprint("F1", i, i));
    batch[7] = c.bad;
    absl::StatusOr<int64_t> added =
        store_->AddFingerprints("mall", "m", "s", batch);
    EXPECT_EQ(added.status().code(), absl::StatusCode::kInvalidArgument)
        << added.status();
    EXPECT_THAT(std::string(added.status().message()), HasSubstr("#7"));
    EXPECT_THAT(std::string(added.status().message()), HasSubstr(c.message));
    EXPECT_EQ(Count("fingerprints"), "0");
  }

  // Within the tolerance, and anywhere on a floor of unknown extent.
  std::vector<FingerprintRecord> ok = {
      MakeFingerprint("F1", 51.5, 31.5), MakeFingerprint("F1", -1.5, 0),
      MakeFingerprint("open", -1000, 1e6),
      MakeFingerprint("F1", 1, 1, kMaxEntriesPerFingerprint)};
  absl::StatusOr<int64_t> added = store_->AddFingerprints("mall", "m", "s", ok);
  ASSERT_TRUE(added.ok()) << added.status();
  EXPECT_EQ(*added, 4);
  absl::StatusOr<FloorRecord> f1 = store_->GetFloor("mall", "F1");
  ASSERT_TRUE(f1.ok()) << f1.status();
  EXPECT_EQ(f1->fingerprints, 3);

  std::vector<FingerprintRecord> too_many(kMaxFingerprintsPerCall + 1,
                                          MakeFingerprint("F1", 1, 1, 0));
  absl::StatusOr<int64_t> big =
      store_->AddFingerprints("mall", "m", "s", too_many);
  EXPECT_EQ(big.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(big.status().message()), HasSubstr("100000"));
  EXPECT_EQ(Count("fingerprints"), "4");

  EXPECT_EQ(store_->AddFingerprints("nope", "m", "s", ok).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->AddFingerprints("mall", "\xff", "s", ok).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Count("fingerprints"), "4");
}

TEST_F(StoreMapsTest, DeleteFingerprintsAndFloors) {
  FillDraft();
  absl::StatusOr<int64_t> deleted = store_->DeleteFingerprints("mall", "F2");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 2);
  EXPECT_EQ(store_->DeleteFingerprints("mall", "F9").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteFingerprints("nope", "").status().code(),
            absl::StatusCode::kNotFound);
  absl::StatusOr<FloorRecord> f1 = store_->GetFloor("mall", "F1");
  ASSERT_TRUE(f1.ok()) << f1.status();
  EXPECT_EQ(f1->fingerprints, 3);

  // Deleting a floor takes its fingerprints and landmarks along.
  ASSERT_TRUE(store_->PutLandmark(MakeLandmark("door", "F2", 2)).ok());
  ASSERT_TRUE(store_->DeleteFloor("mall", "F1").ok());
  EXPECT_EQ(Count("fingerprints"), "0");
  EXPECT_EQ(Count("landmarks", "floor = 'F1'"), "0");
  EXPECT_EQ(Count("landmarks", "floor = 'F2'"), "1");

  ASSERT_TRUE(
      store_->AddFingerprints("mall", "m", "s", {MakeFingerprint("F2", 1, 1)})
          .ok());
  deleted = store_->DeleteFingerprints("mall", "");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 1);
}

TEST_F(StoreMapsTest, CorruptEntriesBlobIsDataLoss) {
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
  ASSERT_TRUE(store_->Publish("mall", "v1", {}).ok());
  ASSERT_TRUE(
      store_->AddFingerprints("mall", "m", "s", {MakeFingerprint("F1", 1, 1)})
          .ok());
  RawDb raw(path_);
  const std::string row = raw.QueryText("SELECT id FROM fingerprints");
  const std::pair<const char*, const char*> cases[] = {
      {"x'01AABB'", "not 1 + 20 per entry"},
      {"x'02'", "format byte 2"},
      {"x''", "empty"},
      // One entry whose RSSI is a NaN.
      {"x'010000000000000000FFFFFFFF0000000000000000'", "non-finite RSSI"}};
  for (const auto& [blob, reason] : cases) {
    SCOPED_TRACE(blob);
    ASSERT_EQ(
        raw.Exec(absl::StrCat("UPDATE fingerprints SET entries = ", blob)),
        SQLITE_OK)
        << raw.last_error();
    bool called = false;
    ModelBuilder build = [&](const MapContent&)
        -> absl::StatusOr<std::map<std::string, std::string>> {
      called = true;
      return std::map<std::string, std::string>{};
    };
    absl::StatusOr<MapVersion> published = store_->Publish("mall", "", build);
    EXPECT_EQ(published.status().code(), absl::StatusCode::kDataLoss)
        << published.status();
    EXPECT_THAT(std::string(published.status().message()),
                HasSubstr(absl::StrCat("fingerprint row ", row)));
    EXPECT_THAT(std::string(published.status().message()), HasSubstr(reason));
    EXPECT_FALSE(called);
    EXPECT_EQ(store_->GetVenue("mall")->published_version, 1);
  }
}

TEST_F(StoreMapsTest, PublishCopiesTheDraftIntoAnImmutableVersion) {
  FillDraft();
  now_ms_ = 1800000000000;
  const std::string blob("heat\0maps\xff", 10);
  int calls = 0;
  ModelBuilder build = [&](const MapContent& draft)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    ++calls;
    EXPECT_EQ(draft.venue_id, "mall");
    EXPECT_EQ(draft.version, 0);
    EXPECT_THAT(Names(draft.floors), ElementsAre("F1", "F2"));
    EXPECT_EQ(draft.floors[0].fingerprints, 3);
    EXPECT_EQ(draft.landmarks.size(), 1u);
    EXPECT_EQ(draft.fingerprints.size(), 5u);
    EXPECT_THAT(draft.models, IsEmpty());
    return std::map<std::string, std::string>{{"wifi", blob}, {"beacon", "b"}};
  };
  absl::StatusOr<MapVersion> v1 = store_->Publish("mall", "first", build);
  ASSERT_TRUE(v1.ok()) << v1.status();
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(v1->version, 1);
  EXPECT_EQ(v1->floors, 2);
  EXPECT_EQ(v1->fingerprints, 5);
  EXPECT_EQ(v1->created_unix_ms, 1800000000000);
  absl::StatusOr<Venue> venue = store_->GetVenue("mall");
  ASSERT_TRUE(venue.ok()) << venue.status();
  EXPECT_EQ(venue->published_version, 1);
  EXPECT_EQ(venue->updated_unix_ms, 1800000000000);

  auto check_v1 = [&] {
    absl::StatusOr<MapContent> loaded = store_->LoadVersion("mall", 1);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ(loaded->venue_id, "mall");
    EXPECT_EQ(loaded->version, 1);
    EXPECT_THAT(Names(loaded->floors), ElementsAre("F1", "F2"));
    EXPECT_EQ(loaded->floors[0].geojson, MakeFloor("F1", 0).geojson);
    EXPECT_EQ(loaded->floors[0].fingerprints, 3);
    EXPECT_EQ(loaded->floors[1].fingerprints, 2);
    EXPECT_EQ(loaded->floors[1].wall_segments, 101);
    ASSERT_EQ(loaded->landmarks.size(), 1u);
    EXPECT_EQ(loaded->landmarks[0].id, "stairs-a");
    EXPECT_THAT(loaded->landmarks[0].connects_floors, ElementsAre("F1", "F2"));
    EXPECT_THAT(loaded->fingerprints, IsEmpty());
    EXPECT_EQ(loaded->models.size(), 2u);
    EXPECT_EQ(loaded->models["wifi"], blob);
    EXPECT_EQ(loaded->models["beacon"], "b");
    absl::StatusOr<FloorRecord> f2 = store_->GetFloor("mall", "F2", 1);
    ASSERT_TRUE(f2.ok()) << f2.status();
    EXPECT_EQ(f2->ordinal, 1);
    absl::StatusOr<std::vector<LandmarkRecord>> landmarks =
        store_->ListLandmarks("mall", "F1", 1);
    ASSERT_TRUE(landmarks.ok()) << landmarks.status();
    EXPECT_EQ(landmarks->size(), 1u);
  };
  check_v1();

  // Edit the draft heavily: version 1 does not change.
  FloorRecord f1 = MakeFloor("F1", 0);
  f1.geojson = "{\"type\":\"FeatureCollection\",\"features\":[\"new\"]}";
  ASSERT_TRUE(store_->PutFloor(f1).ok());
  ASSERT_TRUE(store_->DeleteFloor("mall", "F2").ok());
  ASSERT_TRUE(store_->DeleteLandmark("mall", "stairs-a").ok());
  ASSERT_TRUE(store_->DeleteFingerprints("mall", "").ok());
  check_v1();
  absl::StatusOr<std::vector<FloorRecord>> draft = store_->ListFloors("mall");
  ASSERT_TRUE(draft.ok()) << draft.status();
  EXPECT_THAT(Names(*draft), ElementsAre("F1"));
  EXPECT_EQ((*draft)[0].geojson, f1.geojson);
  EXPECT_EQ(store_->GetFloor("mall", "F2").status().code(),
            absl::StatusCode::kNotFound);

  // Version 2 holds the edited draft; the counts follow.
  absl::StatusOr<MapVersion> v2 = store_->Publish("mall", "second", {});
  ASSERT_TRUE(v2.ok()) << v2.status();
  EXPECT_EQ(v2->version, 2);
  absl::StatusOr<std::vector<MapVersion>> versions =
      store_->ListVersions("mall");
  ASSERT_TRUE(versions.ok()) << versions.status();
  ASSERT_EQ(versions->size(), 2u);
  EXPECT_EQ((*versions)[0].floors, 2);
  EXPECT_EQ((*versions)[0].fingerprints, 5);
  EXPECT_EQ((*versions)[1].floors, 1);
  EXPECT_EQ((*versions)[1].fingerprints, 0);
  absl::StatusOr<MapContent> loaded = store_->LoadVersion("mall", 2);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_THAT(Names(loaded->floors), ElementsAre("F1"));
  EXPECT_EQ(loaded->floors[0].geojson, f1.geojson);
  EXPECT_THAT(loaded->landmarks, IsEmpty());
  EXPECT_THAT(loaded->models, IsEmpty());
  check_v1();
}

// ImportVersion (a replica copying the admin instance's versions): what LoadVersion, GetVenue
// and ListVersions read from one store is written into another as it was, the venue created;
// importing again changes nothing, an older version does not lower the published one, and a
// bad record writes nothing.
TEST_F(StoreMapsTest, ImportVersionCopiesAPublishedVersion) {
  FillDraft();
  const std::string blob("heat\0maps\xff", 10);
  ModelBuilder build = [&](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    return std::map<std::string, std::string>{{"wifi", blob}};
  };
  ASSERT_TRUE(store_->Publish("mall", "first", build).ok());
  ASSERT_TRUE(store_->Publish("mall", "second", build).ok());
  auto venue = store_->GetVenue("mall");
  auto versions = store_->ListVersions("mall");
  ASSERT_TRUE(venue.ok() && versions.ok());
  ASSERT_EQ(versions->size(), 2u);

  StoreOptions options;
  options.now_unix_ms = [this] { return now_ms_.load(); };
  auto replica = Store::Open(dir_ + "/replica.db", options);
  ASSERT_TRUE(replica.ok()) << replica.status();
  for (int i : {1, 0, 1}) {  // the newer one first, then the older, then again
    const MapVersion& v = (*versions)[i];
    auto content = store_->LoadVersion("mall", v.version);
    ASSERT_TRUE(content.ok()) << content.status();
    ASSERT_TRUE((*replica)->ImportVersion(*venue, v, *content).ok());
  }
  auto copied_venue = (*replica)->GetVenue("mall");
  ASSERT_TRUE(copied_venue.ok());
  EXPECT_EQ(copied_venue->name, "Mall");
  EXPECT_EQ(copied_venue->published_version, 2);
  auto copied_versions = (*replica)->ListVersions("mall");
  ASSERT_TRUE(copied_versions.ok());
  ASSERT_EQ(copied_versions->size(), 2u);
  EXPECT_EQ((*copied_versions)[0].note, "first");
  EXPECT_EQ((*copied_versions)[1].fingerprints, (*versions)[1].fingerprints);
  for (int64_t v : {1, 2}) {
    auto original = store_->LoadVersion("mall", v);
    auto copy = (*replica)->LoadVersion("mall", v);
    ASSERT_TRUE(copy.ok()) << copy.status();
    EXPECT_EQ(copy->models, original->models);
    ASSERT_EQ(copy->floors.size(), original->floors.size());
    for (size_t f = 0; f < copy->floors.size(); ++f) {
      EXPECT_EQ(copy->floors[f].name, original->floors[f].name);
      EXPECT_EQ(copy->floors[f].geojson, original->floors[f].geojson);
      EXPECT_EQ(copy->floors[f].fingerprints, original->floors[f].fingerprints);
      EXPECT_EQ(copy->floors[f].width_m, original->floors[f].width_m);
    }
    ASSERT_EQ(copy->landmarks.size(), 1u);
    EXPECT_THAT(copy->landmarks[0].connects_floors, ElementsAre("F1", "F2"));
  }

  // A bad record: nothing written, version 3 absent.
  MapVersion bad_version = (*versions)[1];
  bad_version.version = 3;
  auto content = store_->LoadVersion("mall", 2);
  content->version = 3;
  content->floors[0].name = "not a floor name";
  EXPECT_EQ((*replica)->ImportVersion(*venue, bad_version, *content).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ((*replica)->ListVersions("mall")->size(), 2u);
  MapVersion other = bad_version;
  other.venue_id = "other";
  EXPECT_EQ((*replica)->ImportVersion(*venue, other, *content).code(),
            absl::StatusCode::kInvalidArgument);
  replica->reset();
  for (const char* suffix : {"", "-wal", "-shm"}) {
    std::remove((dir_ + "/replica.db" + suffix).c_str());
  }
}

TEST_F(StoreMapsTest, BuilderErrorLeavesThePreviousVersionAndTheDraft) {
  FillDraft();
  ModelBuilder good = [](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    return std::map<std::string, std::string>{{"wifi", "v1"}};
  };
  ASSERT_TRUE(store_->Publish("mall", "first", good).ok());
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F3", 2)).ok());
  ASSERT_TRUE(
      store_->AddFingerprints("mall", "m", "s", {MakeFingerprint("F3", 1, 1)})
          .ok());
  const std::string before_floors = Count("floors");
  const std::string before_fps = Count("fingerprints");

  ModelBuilder failing = [](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    return absl::ResourceExhaustedError("heat map grid too large");
  };
  absl::StatusOr<MapVersion> failed =
      store_->Publish("mall", "second", failing);
  EXPECT_EQ(failed.status().code(), absl::StatusCode::kResourceExhausted)
      << failed.status();
  EXPECT_THAT(std::string(failed.status().message()),
              HasSubstr("heat map grid too large"));
  EXPECT_THAT(std::string(failed.status().message()),
              HasSubstr("nothing was published"));

  ModelBuilder bad_kind = [](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    return std::map<std::string, std::string>{{"wifi", "x"}, {"a b", "y"}};
  };
  EXPECT_EQ(store_->Publish("mall", "second", bad_kind).status().code(),
            absl::StatusCode::kInternal);

  // Version 1 still serves, with its models; nothing of version 2 exists.
  EXPECT_EQ(store_->GetVenue("mall")->published_version, 1);
  absl::StatusOr<std::vector<MapVersion>> versions =
      store_->ListVersions("mall");
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_EQ(versions->size(), 1u);
  EXPECT_EQ(Count("version_floors", "version = 2"), "0");
  EXPECT_EQ(Count("version_landmarks", "version = 2"), "0");
  EXPECT_EQ(Count("version_models", "version = 2"), "0");
  absl::StatusOr<MapContent> v1 = store_->LoadVersion("mall", 1);
  ASSERT_TRUE(v1.ok()) << v1.status();
  EXPECT_EQ(v1->models["wifi"], "v1");
  EXPECT_EQ(v1->floors.size(), 2u);
  // The draft is intact.
  EXPECT_EQ(Count("floors"), before_floors);
  EXPECT_EQ(Count("fingerprints"), before_fps);
  EXPECT_EQ(before_floors, "3");
  EXPECT_EQ(before_fps, "6");

  // The failed attempts burned no version number.
  absl::StatusOr<MapVersion> v2 = store_->Publish("mall", "second", good);
  ASSERT_TRUE(v2.ok()) << v2.status();
  EXPECT_EQ(v2->version, 2);
  EXPECT_EQ(v2->floors, 3);
  EXPECT_EQ(v2->fingerprints, 6);
}

TEST_F(StoreMapsTest, PublishWithABuilderNeedsFloors) {
  bool called = false;
  ModelBuilder build = [&](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    called = true;
    return std::map<std::string, std::string>{};
  };
  absl::StatusOr<MapVersion> empty = store_->Publish("mall", "", build);
  EXPECT_EQ(empty.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(empty.status().message()), HasSubstr("no floors"));
  EXPECT_FALSE(called);
  EXPECT_EQ(store_->GetVenue("mall")->published_version, 0);
  EXPECT_EQ(store_->Publish("nope", "", build).status().code(),
            absl::StatusCode::kNotFound);

  // Without a builder an empty draft publishes an empty version.
  absl::StatusOr<MapVersion> bare = store_->Publish("mall", "", {});
  ASSERT_TRUE(bare.ok()) << bare.status();
  EXPECT_EQ(bare->floors, 0);
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
  EXPECT_TRUE(store_->Publish("mall", "", build).ok());
  EXPECT_TRUE(called);
}

TEST_F(StoreMapsTest, UnknownVenueVersionAndFloor) {
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
  ASSERT_TRUE(store_->Publish("mall", "", {}).ok());
  EXPECT_EQ(store_->ListFloors("nope").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->ListFloors("Bad/Id").status().code(),
            absl::StatusCode::kInvalidArgument);
  absl::StatusOr<std::vector<FloorRecord>> v5 = store_->ListFloors("mall", 5);
  EXPECT_EQ(v5.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(v5.status().message()), HasSubstr("version 5"));
  EXPECT_EQ(store_->ListFloors("mall", -1).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->GetFloor("mall", "F1", 2).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetFloor("mall", "F2", 1).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetFloor("mall", "", 0).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->ListLandmarks("mall", "", 9).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->LoadVersion("mall", 0).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->LoadVersion("mall", 2).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->LoadVersion("nope", 1).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteFloor("nope", "F1").code(),
            absl::StatusCode::kNotFound);
  EXPECT_TRUE(store_->LoadVersion("mall", 1).ok());
  EXPECT_TRUE(store_->GetFloor("mall", "F1", 1).ok());
}

TEST_F(StoreMapsTest, DeletingAVenueCascadesToEverything) {
  FillDraft();
  ModelBuilder build = [](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    return std::map<std::string, std::string>{{"wifi", "m"}};
  };
  ASSERT_TRUE(store_->Publish("mall", "", build).ok());
  ASSERT_TRUE(store_->Publish("mall", "", build).ok());
  Venue other;
  other.id = "other";
  ASSERT_TRUE(store_->CreateVenue(other).ok());
  FloorRecord floor = MakeFloor("F1", 0);
  floor.venue_id = "other";
  ASSERT_TRUE(store_->PutFloor(floor).ok());
  ASSERT_TRUE(store_->Publish("other", "", build).ok());

  const char* tables[] = {
      "floors",         "landmarks",         "fingerprints",  "map_versions",
      "version_floors", "version_landmarks", "version_models"};
  for (const char* table : tables) {
    EXPECT_NE(Count(table, "venue_id = 'mall'"), "0") << table;
  }
  ASSERT_TRUE(store_->DeleteVenue("mall").ok());
  for (const char* table : tables) {
    EXPECT_EQ(Count(table, "venue_id = 'mall'"), "0") << table;
  }
  EXPECT_EQ(Count("floors", "venue_id = 'other'"), "1");
  EXPECT_EQ(Count("version_floors", "venue_id = 'other'"), "1");
  EXPECT_EQ(Count("version_models", "venue_id = 'other'"), "1");
  absl::StatusOr<MapContent> kept = store_->LoadVersion("other", 1);
  ASSERT_TRUE(kept.ok()) << kept.status();
  EXPECT_EQ(kept->floors.size(), 1u);
}

TEST_F(StoreMapsTest, DeviceCalibrationUpsert) {
  absl::StatusOr<std::optional<DeviceCalibration>> none =
      store_->GetDeviceCalibration("phone-1");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_FALSE(none->has_value());

  now_ms_ = 100;
  DeviceCalibration c;
  c.device_id = "phone-1";
  c.fit.bias[0] = 0.1;
  c.fit.bias[1] = -0.2;
  c.fit.bias[2] = 0.3;
  c.fit.scale[0] = 1.01;
  c.fit.scale[1] = 0.99;
  c.fit.scale[2] = 1.002;
  c.static_sets = 12;
  c.residual = 0.004;
  c.updated_unix_ms = 42;  // Ignored.
  ASSERT_TRUE(store_->PutDeviceCalibration(c).ok());
  absl::StatusOr<std::optional<DeviceCalibration>> got =
      store_->GetDeviceCalibration("phone-1");
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_TRUE(got->has_value());
  EXPECT_EQ((*got)->device_id, "phone-1");
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ((*got)->fit.bias[i], c.fit.bias[i]) << i;
    EXPECT_EQ((*got)->fit.scale[i], c.fit.scale[i]) << i;
  }
  EXPECT_EQ((*got)->static_sets, 12);
  EXPECT_EQ((*got)->residual, 0.004);
  EXPECT_EQ((*got)->updated_unix_ms, 100);

  now_ms_ = 200;
  c.fit.bias[2] = 0.5;
  c.static_sets = 20;
  ASSERT_TRUE(store_->PutDeviceCalibration(c).ok());
  got = store_->GetDeviceCalibration("phone-1");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_EQ((*got)->fit.bias[2], 0.5);
  EXPECT_EQ((*got)->static_sets, 20);
  EXPECT_EQ((*got)->updated_unix_ms, 200);
  EXPECT_EQ(Count("device_calibrations"), "1");

  DeviceCalibration bad = c;
  bad.fit.scale[1] = 0;
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(),
            absl::StatusCode::kInvalidArgument);
  bad = c;
  bad.fit.bias[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(),
            absl::StatusCode::kInvalidArgument);
  bad = c;
  bad.static_sets = -1;
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(),
            absl::StatusCode::kInvalidArgument);
  bad = c;
  bad.device_id = "";
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->GetDeviceCalibration("").status().code(),
            absl::StatusCode::kInvalidArgument);
  got = store_->GetDeviceCalibration("phone-1");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_EQ((*got)->fit.bias[0], 0.1) << "a refused put changes nothing";
}

TEST_F(StoreMapsTest, DeviceCalibrationKeepsItsSetsAndACollectingDeviceHasNoFit) {
  auto set = [](double x, double y, double z, int64_t t) {
    engine::CalibrationSet s;
    s.mean = Eigen::Vector3d(x, y, z);
    s.stddev = Eigen::Vector3d(0.02, 0.021, 0.019);
    s.num_samples = 300;
    s.start_us = t;
    s.end_us = t + 6'000'000;
    return s;
  };
  // Collecting: five sets, no fit yet.
  DeviceCalibration c;
  c.device_id = "phone-2";
  c.fitted = false;
  for (int k = 0; k < 5; ++k) c.sets.push_back(set(0.1 * k, 9.8, -0.2 * k, k * 10'000'000LL));
  ASSERT_TRUE(store_->PutDeviceCalibration(c).ok());
  absl::StatusOr<std::optional<DeviceCalibration>> got =
      store_->GetDeviceCalibration("phone-2");
  ASSERT_TRUE(got.ok() && got->has_value()) << got.status();
  EXPECT_FALSE((*got)->fitted);
  ASSERT_EQ((*got)->sets.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ((*got)->sets[k].mean, c.sets[k].mean) << "in order, exactly";
    EXPECT_EQ((*got)->sets[k].stddev, c.sets[k].stddev);
    EXPECT_EQ((*got)->sets[k].num_samples, 300);
    EXPECT_EQ((*got)->sets[k].start_us, c.sets[k].start_us);
    EXPECT_EQ((*got)->sets[k].end_us, c.sets[k].end_us);
  }
  EXPECT_EQ(Count("device_calibrations", "device_id = 'phone-2'"), "0");

  // Fitted on seven: the put replaces the sets, not adds to them.
  c.fitted = true;
  c.fit.bias[0] = 0.05;
  c.static_sets = 7;
  c.sets.push_back(set(3, 9, 1, 90'000'000));
  c.sets.push_back(set(-3, 9, 1, 99'000'000));
  ASSERT_TRUE(store_->PutDeviceCalibration(c).ok());
  got = store_->GetDeviceCalibration("phone-2");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_TRUE((*got)->fitted);
  EXPECT_EQ((*got)->fit.bias[0], 0.05);
  EXPECT_EQ((*got)->sets.size(), 7u);
  EXPECT_EQ(Count("device_calibration_sets", "device_id = 'phone-2'"), "7");

  // Bad sets are refused and change nothing.
  DeviceCalibration bad = c;
  bad.sets[3].mean.y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(), absl::StatusCode::kInvalidArgument);
  bad = c;
  bad.sets[0].num_samples = 0;
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(), absl::StatusCode::kInvalidArgument);
  bad = c;
  bad.sets[0].end_us = bad.sets[0].start_us - 1;
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(), absl::StatusCode::kInvalidArgument);
  bad = c;
  bad.sets.assign(kMaxCalibrationSets + 1, set(0, 9.8, 0, 0));
  EXPECT_EQ(store_->PutDeviceCalibration(bad).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Count("device_calibration_sets", "device_id = 'phone-2'"), "7");

  // Back to collecting (e.g. the fit was judged wrong): the fit row goes.
  c.fitted = false;
  ASSERT_TRUE(store_->PutDeviceCalibration(c).ok());
  got = store_->GetDeviceCalibration("phone-2");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_FALSE((*got)->fitted);
  EXPECT_EQ(Count("device_calibrations", "device_id = 'phone-2'"), "0");
}

TEST_F(StoreMapsTest, DeviceModelUpsert) {
  absl::StatusOr<std::optional<DeviceModelState>> none =
      store_->GetDeviceModel("Pixel 7");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_FALSE(none->has_value());
  now_ms_ = 300;
  DeviceModelState m;
  m.model = "Pixel 7";
  m.rssi_offset_db = -3.5;
  m.weight = 12;
  ASSERT_TRUE(store_->PutDeviceModel(m).ok());
  m.rssi_offset_db = -4.25;
  m.weight = 20;
  now_ms_ = 400;
  ASSERT_TRUE(store_->PutDeviceModel(m).ok());
  absl::StatusOr<std::optional<DeviceModelState>> got =
      store_->GetDeviceModel("Pixel 7");
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_TRUE(got->has_value());
  EXPECT_EQ((*got)->model, "Pixel 7");
  EXPECT_EQ((*got)->rssi_offset_db, -4.25);
  EXPECT_EQ((*got)->weight, 20);
  EXPECT_EQ((*got)->updated_unix_ms, 400);
  EXPECT_EQ(Count("device_models"), "1");

  DeviceModelState bad = m;
  bad.weight = -1;
  EXPECT_EQ(store_->PutDeviceModel(bad).code(),
            absl::StatusCode::kInvalidArgument);
  bad = m;
  bad.rssi_offset_db = std::numeric_limits<double>::infinity();
  EXPECT_EQ(store_->PutDeviceModel(bad).code(),
            absl::StatusCode::kInvalidArgument);
  bad = m;
  bad.model = std::string(kMaxDeviceModelBytes + 1, 'm');
  EXPECT_EQ(store_->PutDeviceModel(bad).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(StoreMapsTest, DeviceWalkerUpsert) {
  absl::StatusOr<std::optional<DeviceWalkerState>> none = store_->GetDeviceWalker("phone-1");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_FALSE(none->has_value());
  now_ms_ = 300;
  DeviceWalkerState w;
  w.device_id = "phone-1";
  w.step_scale = 1.12;
  w.steps = 118;
  ASSERT_TRUE(store_->PutDeviceWalker(w).ok());
  w.step_scale = 1.15;
  w.steps = 240;
  now_ms_ = 400;
  ASSERT_TRUE(store_->PutDeviceWalker(w).ok());
  absl::StatusOr<std::optional<DeviceWalkerState>> got = store_->GetDeviceWalker("phone-1");
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_TRUE(got->has_value());
  EXPECT_EQ((*got)->device_id, "phone-1");
  EXPECT_EQ((*got)->step_scale, 1.15);
  EXPECT_EQ((*got)->steps, 240);
  EXPECT_EQ((*got)->updated_unix_ms, 400);
  EXPECT_EQ(Count("device_walkers"), "1");

  DeviceWalkerState bad = w;
  bad.steps = -1;
  EXPECT_EQ(store_->PutDeviceWalker(bad).code(), absl::StatusCode::kInvalidArgument);
  for (double scale : {0.0, 0.29, 3.1, std::numeric_limits<double>::quiet_NaN()}) {
    bad = w;
    bad.step_scale = scale;
    EXPECT_EQ(store_->PutDeviceWalker(bad).code(), absl::StatusCode::kInvalidArgument) << scale;
  }
  bad = w;
  bad.device_id = "";
  EXPECT_EQ(store_->PutDeviceWalker(bad).code(), absl::StatusCode::kInvalidArgument);
  got = store_->GetDeviceWalker("phone-1");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_EQ((*got)->step_scale, 1.15) << "a refused put leaves the stored state";
}

TEST_F(StoreMapsTest, ReadsDoNotWaitForAPublishInProgress) {
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F1", 0)).ok());
  ASSERT_TRUE(store_->Publish("mall", "first", {}).ok());
  ASSERT_TRUE(store_->PutFloor(MakeFloor("F2", 1)).ok());

  std::promise<void> builder_entered;
  std::promise<void> reader_done;
  std::shared_future<void> reader_done_future =
      reader_done.get_future().share();
  std::atomic<bool> reader_finished_first{false};
  ModelBuilder slow = [&](const MapContent&)
      -> absl::StatusOr<std::map<std::string, std::string>> {
    builder_entered.set_value();
    // Stands in for seconds of heat-map work. Waits for the reader, with a
    // generous bound: if reads were serialised behind Publish, the reader
    // could only finish after this returns, and the flag stays false.
    reader_finished_first =
        reader_done_future.wait_for(std::chrono::seconds(10)) ==
        std::future_status::ready;
    return std::map<std::string, std::string>{{"wifi", "v2"}};
  };
  std::thread publisher([&] {
    absl::StatusOr<MapVersion> v2 = store_->Publish("mall", "second", slow);
    EXPECT_TRUE(v2.ok()) << v2.status();
  });
  builder_entered.get_future().wait();

  // Publish holds the write lock now. Reads see the last committed state.
  absl::StatusOr<Venue> venue = store_->GetVenue("mall");
  ASSERT_TRUE(venue.ok()) << venue.status();
  EXPECT_EQ(venue->published_version, 1);
  absl::StatusOr<std::vector<FloorRecord>> draft = store_->ListFloors("mall");
  ASSERT_TRUE(draft.ok()) << draft.status();
  EXPECT_THAT(Names(*draft), ElementsAre("F1", "F2"));
  absl::StatusOr<std::vector<MapVersion>> versions =
      store_->ListVersions("mall");
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_EQ(versions->size(), 1u);
  absl::StatusOr<MapContent> v1 = store_->LoadVersion("mall", 1);
  ASSERT_TRUE(v1.ok()) << v1.status();
  EXPECT_THAT(Names(v1->floors), ElementsAre("F1"));
  EXPECT_EQ(store_->LoadVersion("mall", 2).status().code(),
            absl::StatusCode::kNotFound);
  reader_done.set_value();

  publisher.join();
  EXPECT_TRUE(reader_finished_first)
      << "reads waited for the Publish in progress";
  // After the commit, reads see version 2.
  venue = store_->GetVenue("mall");
  ASSERT_TRUE(venue.ok()) << venue.status();
  EXPECT_EQ(venue->published_version, 2);
  absl::StatusOr<MapContent> v2 = store_->LoadVersion("mall", 2);
  ASSERT_TRUE(v2.ok()) << v2.status();
  EXPECT_EQ(v2->models["wifi"], "v2");
}

TEST(StoreMapsMemoryTest, InMemoryStoreUsesOneConnection) {
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(":memory:");
  ASSERT_TRUE(store.ok()) << store.status();
  Venue venue;
  venue.id = "mall";
  ASSERT_TRUE((*store)->CreateVenue(venue).ok());
  ASSERT_TRUE((*store)->PutFloor(MakeFloor("F1", 0)).ok());
  absl::StatusOr<std::vector<FloorRecord>> floors =
      (*store)->ListFloors("mall");
  ASSERT_TRUE(floors.ok()) << floors.status();
  EXPECT_THAT(Names(*floors), ElementsAre("F1"));
  absl::StatusOr<MapVersion> v1 = (*store)->Publish(
      "mall", "",
      [](const MapContent&)
          -> absl::StatusOr<std::map<std::string, std::string>> {
        return std::map<std::string, std::string>{{"wifi", "w"}};
      });
  ASSERT_TRUE(v1.ok()) << v1.status();
  absl::StatusOr<MapContent> loaded = (*store)->LoadVersion("mall", 1);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->models["wifi"], "w");
}

// UpdateDeviceCalibration reads and writes in one transaction: writers that
// each add a set to what is stored all keep theirs, however they interleave.
TEST_F(StoreMapsTest, ConcurrentCalibrationUpdatesKeepEveryWritersSets) {
  constexpr int kWriters = 8, kEach = 3;
  std::vector<std::thread> writers;
  std::atomic<int> failures{0};
  for (int w = 0; w < kWriters; ++w) {
    writers.emplace_back([&, w] {
      for (int k = 0; k < kEach; ++k) {
        const int64_t id = w * kEach + k;
        absl::Status st = store_->UpdateDeviceCalibration(
            "shared-phone", [id](const std::optional<DeviceCalibration>& stored) {
              DeviceCalibration c = stored.value_or(DeviceCalibration{});
              c.fitted = false;
              engine::CalibrationSet set;
              set.mean = Eigen::Vector3d(0.1 * static_cast<double>(id), 9.8, 0);
              set.num_samples = 100;
              set.start_us = id;
              set.end_us = id + 1;
              c.sets.push_back(set);
              return std::optional<DeviceCalibration>(c);
            });
        if (!st.ok()) ++failures;
      }
    });
  }
  for (std::thread& t : writers) t.join();
  EXPECT_EQ(failures.load(), 0);
  auto got = store_->GetDeviceCalibration("shared-phone");
  ASSERT_TRUE(got.ok() && got->has_value()) << got.status();
  std::set<int64_t> starts;
  for (const auto& set : (*got)->sets) starts.insert(set.start_us);
  EXPECT_EQ(starts.size(), static_cast<size_t>(kWriters * kEach));

  // nullopt leaves the row as it is; an invalid result is refused and changes nothing.
  EXPECT_TRUE(store_->UpdateDeviceCalibration("shared-phone", [](const auto&) {
                      return std::optional<DeviceCalibration>();
                    }).ok());
  EXPECT_EQ(store_->UpdateDeviceCalibration("shared-phone", [](const auto& stored) {
              DeviceCalibration c = *stored;
              c.sets[0].mean.x() = NAN;
              return std::optional<DeviceCalibration>(c);
            }).code(),
            absl::StatusCode::kInvalidArgument);
  got = store_->GetDeviceCalibration("shared-phone");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_EQ((*got)->sets.size(), static_cast<size_t>(kWriters * kEach));
  EXPECT_EQ(store_->UpdateDeviceCalibration("", [](const auto& s) { return s; }).code(),
            absl::StatusCode::kInvalidArgument);
}

// VenueCache (snapshot.h): the newest version asked for is held; an older one
// lives while a session pins it, is shared meanwhile, and is then released.
TEST_F(StoreMapsTest, TheVenueCacheKeepsTheNewestVersionAndThePinnedOnes) {
  ASSERT_NO_FATAL_FAILURE(PutSquareFloor());
  for (const char* note : {"v1", "v2", "v3"}) ASSERT_TRUE(store_->Publish("mall", note, {}).ok());
  VenueCache cache(store_.get(), SnapshotOptions());
  auto v1 = cache.Get("mall", 1);
  ASSERT_TRUE(v1.ok()) << v1.status();
  std::shared_ptr<const engine::Venue> pinned = *v1;  // a session on version 1
  std::weak_ptr<const engine::Venue> v2;
  {
    auto got = cache.Get("mall", 2);
    ASSERT_TRUE(got.ok()) << got.status();
    v2 = *got;
  }
  EXPECT_FALSE(v2.expired());  // the newest so far: held without a session
  ASSERT_TRUE(cache.Get("mall", 3).ok());
  EXPECT_TRUE(v2.expired());   // superseded and unpinned: released
  EXPECT_EQ(cache.live(), 2u);  // version 3, and version 1 for its session
  auto again = cache.Get("mall", 1);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->get(), pinned.get());  // shared, not rebuilt
  again->reset();
  v1->reset();
  pinned.reset();
  EXPECT_EQ(cache.live(), 1u);
  // An older version asked for later does not displace the newest.
  std::weak_ptr<const engine::Venue> v3 = *cache.Get("mall", 3);
  ASSERT_TRUE(cache.Get("mall", 2).ok());
  EXPECT_FALSE(v3.expired());
  EXPECT_FALSE(cache.Get("mall", 9).ok());
  EXPECT_FALSE(cache.Get("nowhere", 1).ok());
  // A deleted venue is not held any more.
  cache.Forget("mall");
  EXPECT_TRUE(v3.expired());
  EXPECT_EQ(cache.live(), 0u);
}

// A loaded snapshot's WiFi model comes with the lattices the sessions' searches read
// (engine::PrepareSearch): the first search must not build them under the model's lock while
// every other session's search waits.
TEST_F(StoreMapsTest, ALoadedVenueHasItsSearchLatticesBuilt) {
  ASSERT_NO_FATAL_FAILURE(PutSquareFloor());
  std::vector<FingerprintRecord> survey;
  for (double y = 1; y < 20; y += 2) {
    for (double x = 1; x < 20; x += 2) survey.push_back(MakeFingerprint("F1", x, y));
  }
  ASSERT_TRUE(store_->AddFingerprints("mall", "Pixel 7", "grid", survey).ok());
  const SnapshotOptions options;
  ASSERT_TRUE(store_
                  ->Publish("mall", "with heat maps",
                            [&](const MapContent& draft) { return BuildModels(draft, options); })
                  .ok());
  VenueCache cache(store_.get(), options);
  auto venue = cache.Get("mall", 1);
  ASSERT_TRUE(venue.ok()) << venue.status();
  const engine::WifiModel* model = (*venue)->wifi_model();
  ASSERT_NE(model, nullptr);
  const size_t bytes = model->MemoryBytes();
  const engine::WifiLocateOptions search;
  EXPECT_NE(model->LatticeOf(search.coarse_step_m), nullptr);
  EXPECT_NE(model->LatticeOf(search.coarse_step_m * search.prescreen_step_factor), nullptr);
  EXPECT_EQ(model->MemoryBytes(), bytes);  // nothing built by those calls
  EXPECT_NE(model->LatticeOf(5.0), nullptr);
  EXPECT_GT(model->MemoryBytes(), bytes);  // while another step is built on first use
}


// Publish stores the version's routing graph with it; the venue built from the version reads
// that graph (not a new one) and gets its places, named and categorised by the GeoJSON.
TEST_F(StoreMapsTest, PublishStoresTheRoutingGraphAndTheVenueHasItsPlaces) {
  FloorRecord floor = MakeFloor("F1", 0, 20, 20);
  floor.geojson = R"({"type":"FeatureCollection","features":[
    {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
     "coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}},
    {"type":"Feature","id":"shop-7","properties":{"name":"Tea House","xins:category":"Cafe"},
     "geometry":{"type":"Polygon","coordinates":[[[0.00012,0.00012],[0.00018,0.00012],
     [0.00018,0.00018],[0.00012,0.00018],[0.00012,0.00012]]]}},
    {"type":"Feature","properties":{"xins:id":"wc","xins:category":"toilet","xins:cross":0.5},
     "geometry":{"type":"Polygon","coordinates":[[[0.00002,0.00002],[0.00006,0.00002],
     [0.00006,0.00006],[0.00002,0.00006],[0.00002,0.00002]]]}}]})";
  ASSERT_TRUE(store_->PutFloor(floor).ok());
  const SnapshotOptions options;
  ASSERT_TRUE(store_
                  ->Publish("mall", "routed",
                            [&](const MapContent& draft) { return BuildModels(draft, options); })
                  .ok());
  auto content = store_->LoadVersion("mall", 1);
  ASSERT_TRUE(content.ok()) << content.status();
  ASSERT_EQ(content->models.count(kRoutingModelKind), 1u);
  EXPECT_EQ(content->models.count(kWifiModelKind), 0u);  // no survey, no heat maps

  VenueCache cache(store_.get(), options);
  auto venue = cache.Get("mall", 1);
  ASSERT_TRUE(venue.ok()) << venue.status();
  const engine::RoutingGraph* graph = (*venue)->routing();
  ASSERT_NE(graph, nullptr);
  EXPECT_GT(graph->num_nodes(), 100u);
  EXPECT_EQ(graph->Serialize(), content->models.at(kRoutingModelKind));
  const engine::PlaceIndex* places = (*venue)->places();
  ASSERT_NE(places, nullptr);
  ASSERT_EQ(places->places().size(), 2u);
  const engine::Place& tea = places->places()[places->FindById("shop-7")];
  EXPECT_EQ(tea.name, "Tea House");
  EXPECT_EQ(tea.category, "cafe");
  EXPECT_TRUE(tea.has_entrance);
  EXPECT_EQ(places->OfCategory("toilet").size(), 1u);

  // A stored graph that does not fit (here: damaged) is not used; the venue builds its own.
  RawDb raw(path_);
  raw.Exec("UPDATE version_models SET blob = x'00' WHERE kind = 'routing'");
  VenueCache fresh(store_.get(), options);
  auto rebuilt = fresh.Get("mall", 1);
  ASSERT_TRUE(rebuilt.ok()) << rebuilt.status();
  ASSERT_NE((*rebuilt)->routing(), nullptr);
  EXPECT_EQ((*rebuilt)->routing()->Serialize(), content->models.at(kRoutingModelKind));
}


// A landmark's place category, set through MapAdmin: kept in the draft and the version, read
// into the venue's places; one that is not a lower-case word is refused.
TEST_F(StoreMapsTest, ALandmarksCategoryIsKeptPublishedAndMadeAPlaceCategory) {
  ASSERT_NO_FATAL_FAILURE(PutSquareFloor());
  LandmarkRecord atm = MakeLandmark("atm-1", "F1", 6);
  atm.geojson = R"({"type":"Polygon","coordinates":[[[0.00002,0.00002],[0.00004,0.00002],
    [0.00004,0.00004],[0.00002,0.00004],[0.00002,0.00002]]]})";
  atm.category = "atm";
  ASSERT_TRUE(store_->PutLandmark(atm).ok());
  auto listed = store_->ListLandmarks("mall", "", 0);
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->size(), 1u);
  EXPECT_EQ((*listed)[0].category, "atm");
  for (const char* bad : {"ATM", "two words", "caf\xc3\xa9"}) {
    LandmarkRecord b = atm;
    b.id = "bad";
    b.category = bad;
    auto put = store_->PutLandmark(b);
    ASSERT_FALSE(put.ok()) << bad;
    EXPECT_EQ(put.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(put.status().message().find("category"), std::string::npos) << put.status();
  }
  const SnapshotOptions options;
  ASSERT_TRUE(store_
                  ->Publish("mall", "with an atm",
                            [&](const MapContent& draft) { return BuildModels(draft, options); })
                  .ok());
  auto content = store_->LoadVersion("mall", 1);
  ASSERT_TRUE(content.ok()) << content.status();
  ASSERT_EQ(content->landmarks.size(), 1u);
  EXPECT_EQ(content->landmarks[0].category, "atm");
  VenueCache cache(store_.get(), options);
  auto venue = cache.Get("mall", 1);
  ASSERT_TRUE(venue.ok()) << venue.status();
  const auto atms = (*venue)->places()->OfCategory("atm");
  ASSERT_EQ(atms.size(), 1u);
  EXPECT_EQ((*venue)->places()->places()[atms[0]].id, "atm-1");
}

}  // namespace
}  // namespace xins::mapstore
