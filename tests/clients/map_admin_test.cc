// The local-file readers behind xins-survey's steps (the RPCs themselves are exercised against
// a real xinsd by tests/integration/survey_tool_test.py).
#include "xins/client/map_admin.h"

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

namespace xins::client {
namespace {

namespace fs = std::filesystem;

class MapAdminFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("map_admin_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p.string();
  }

  fs::path dir_;
};

TEST_F(MapAdminFilesTest, ReadsOneFingerprintPerLineSkippingBlankLines) {
  const std::string path = Write(
      "s.jsonl",
      "{\"floor\":\"F1\",\"xM\":3,\"yM\":4.5,\"positionSigmaM\":0.5,"
      "\"wifi\":{\"tUs\":\"1600000000000000\",\"aps\":[{\"bssid\":\"02:00:00:00:00:01\","
      "\"rssiDbm\":-50}]}}\n"
      "\n"
      "{\"floor\":\"F2\",\"x_m\":1,\"y_m\":2}\n");
  auto fps = ReadFingerprintsJsonl(path);
  ASSERT_TRUE(fps.ok()) << fps.status();
  ASSERT_EQ(fps->size(), 2u);
  EXPECT_EQ((*fps)[0].floor(), "F1");
  EXPECT_DOUBLE_EQ((*fps)[0].y_m(), 4.5);
  ASSERT_EQ((*fps)[0].wifi().aps_size(), 1);
  EXPECT_EQ((*fps)[0].wifi().aps(0).rssi_dbm(), -50);
  EXPECT_EQ((*fps)[0].wifi().t_us(), 1600000000000000);
  EXPECT_EQ((*fps)[1].floor(), "F2");
}

TEST_F(MapAdminFilesTest, MalformedLineIsAnErrorNamingTheLine) {
  const std::string path = Write("s.jsonl",
                                 "{\"floor\":\"F1\",\"xM\":3,\"yM\":4}\n"
                                 "\n"
                                 "{\"floor\":\"F1\",\"xM\":\"three\"}\n"
                                 "{\"floor\":\"F1\",\"xM\":3,\"yM\":4}\n");
  auto fps = ReadFingerprintsJsonl(path);
  ASSERT_FALSE(fps.ok());
  EXPECT_EQ(fps.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(fps.status().message().find(path + ":3:"), absl::string_view::npos)
      << fps.status();
  EXPECT_EQ(fps.status().message().find('\n'), absl::string_view::npos) << "one line";
  Write("u.jsonl", "{\"floor\":\"F1\",\"no_such_field\":1}\n");
  auto unknown = ReadFingerprintsJsonl((dir_ / "u.jsonl").string());
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find(":1:"), absl::string_view::npos);
  EXPECT_FALSE(ReadFingerprintsJsonl((dir_ / "missing.jsonl").string()).ok());
}

TEST_F(MapAdminFilesTest, FloorDirGivesGeoJsonNameAndExtent) {
  Write("site/F2/geojson_map.json", "{\"type\":\"FeatureCollection\",\"features\":[]}");
  Write("site/F2/floor_info.json", "{\"map_info\": {\"height\": 12.5, \"width\": 30}}");
  auto floor = FloorFromIlcDir((dir_ / "site" / "F2").string() + "/", "mall");
  ASSERT_TRUE(floor.ok()) << floor.status();
  EXPECT_EQ(floor->venue_id(), "mall");
  EXPECT_EQ(floor->name(), "F2");
  EXPECT_EQ(floor->geojson(), "{\"type\":\"FeatureCollection\",\"features\":[]}");
  EXPECT_DOUBLE_EQ(floor->extent().width_m(), 30);
  EXPECT_DOUBLE_EQ(floor->extent().height_m(), 12.5);
  auto renamed = FloorFromIlcDir((dir_ / "site" / "F2").string(), "mall", "B1");
  ASSERT_TRUE(renamed.ok());
  EXPECT_EQ(renamed->name(), "B1");

  Write("site/F3/geojson_map.json", "{}");
  Write("site/F3/floor_info.json", "[1, 2]");
  auto bad = FloorFromIlcDir((dir_ / "site" / "F3").string(), "mall");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("floor_info.json"), absl::string_view::npos);
  EXPECT_FALSE(FloorFromIlcDir((dir_ / "site" / "F9").string(), "mall").ok());
}

TEST_F(MapAdminFilesTest, TokenIsTrimmedAndMustExist) {
  auto token = ReadAdminToken(Write("token", "secret-token-value\n"));
  ASSERT_TRUE(token.ok());
  EXPECT_EQ(*token, "secret-token-value");
  EXPECT_EQ(ReadAdminToken((dir_ / "none").string()).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(ReadAdminToken(Write("empty", " \n")).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace xins::client
