// Tests for engine/src/x/wifi_types.cc: MAC parsing and iBeacon ids.
#include "xins/engine/x/wifi_types.h"

#include <set>
#include <string>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

TEST(WifiTypesTest, ParsesAndFormatsMacs) {
  ApId id = 0;
  ASSERT_TRUE(ParseMac("04:40:a9:a1:a6:40", &id));
  EXPECT_EQ(id, 0x0440a9a1a640ull);
  EXPECT_EQ(FormatMac(id), "04:40:a9:a1:a6:40");
  ASSERT_TRUE(ParseMac("FF-FF-FF-FF-FF-FE", &id));
  EXPECT_EQ(id, 0xfffffffffffeull);
  EXPECT_LT(id, ApId{1} << 48);
  EXPECT_FALSE(IsBeaconId(id));
}

TEST(WifiTypesTest, RefusesBadMacsWithoutTouchingTheOutput) {
  for (const char* bad :
       {"", "04:40:a9:a1:a6", "04:40:a9:a1:a6:4g", "04:40:a9:a1:a6:400",
        "0440a9a1a640xxxxx", "04:40:a9:a1:a6:4", " 4:40:a9:a1:a6:40"}) {
    ApId id = 7;
    EXPECT_FALSE(ParseMac(bad, &id)) << bad;
    EXPECT_EQ(id, 7u) << bad;
  }
}

TEST(WifiTypesTest, BeaconIdsAreSyntheticStableAndDistinct) {
  const ApId a = BeaconId("FB349B5F-8000-0080-0010-00003CFE0000", 30294, 30264);
  EXPECT_TRUE(IsBeaconId(a));
  // Case and dashes do not matter; major and minor do.
  EXPECT_EQ(a, BeaconId("fb349b5f80000080001000003cfe0000", 30294, 30264));
  EXPECT_NE(a, BeaconId("FB349B5F-8000-0080-0010-00003CFE0000", 30264, 30294));
  std::set<ApId> ids;
  for (uint32_t major = 0; major < 50; ++major) {
    for (uint32_t minor = 0; minor < 50; ++minor) {
      ids.insert(
          BeaconId("616C6970-6179-626F-7869-626561636F6A", major, minor));
    }
  }
  EXPECT_EQ(ids.size(), 2500u);
  EXPECT_EQ(FormatMac(a).rfind("beacon:", 0), 0u);
}

// Two advertisers under one (uuid, major, minor), as 277 are in the ILC site2 data: their MACs
// keep them apart, the same MAC in either case and separator is one beacon, and a sighting
// without a (parsable) MAC falls back to the key alone.
TEST(WifiTypesTest, BeaconIdsTellAdvertisersApartByMac) {
  const char kUuid[] = "FDA50693-A4E2-4FB1-AFCF-C6EB07647825";
  const ApId one = BeaconId(kUuid, 10073, 61418, "c8:2b:96:01:02:03");
  const ApId other = BeaconId(kUuid, 10073, 61418, "c8:2b:96:0a:0b:0c");
  EXPECT_TRUE(IsBeaconId(one));
  EXPECT_TRUE(IsBeaconId(other));
  EXPECT_NE(one, other);
  EXPECT_EQ(one, BeaconId(kUuid, 10073, 61418, "C8-2B-96-01-02-03"));
  const ApId keyed = BeaconId(kUuid, 10073, 61418);
  EXPECT_NE(keyed, one);
  EXPECT_EQ(keyed, BeaconId(kUuid, 10073, 61418, ""));
  EXPECT_EQ(keyed, BeaconId(kUuid, 10073, 61418, "not a mac"));
}

}  // namespace
}  // namespace xins::engine
