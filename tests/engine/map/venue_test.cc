#include "xins/engine/map/venue.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace xins::engine {
namespace {

TEST(VenueTest, FloorOrdinalFromName) {
  struct Case {
    const char* name;
    int ordinal;
  };
  const Case good[] = {{"B1", -1},  {"B2", -2}, {"b3", -3}, {"B-1", -1},
                       {"1B", -1},  {"-2", -2}, {"F1", 0},  {"F2", 1},
                       {"F8", 7},   {"f10", 9}, {"1F", 0},  {"3F", 2},
                       {"L1", 0},   {"L4", 3},  {"G", 0},   {"GF", 0},
                       {" F3 ", 2}, {"1", 0},   {"12", 11}};
  for (const Case& c : good) {
    int ordinal = 12345;
    EXPECT_TRUE(FloorOrdinalFromName(c.name, &ordinal)) << c.name;
    EXPECT_EQ(ordinal, c.ordinal) << c.name;
  }
  const char* bad[] = {"",     "F",     "B",   "F0",  "0",   "B0", "roof",
                       "F1.5", "F9999", "FF1", "B1F", "--1", "F-1"};
  for (const char* name : bad) {
    int ordinal = 12345;
    EXPECT_FALSE(FloorOrdinalFromName(name, &ordinal)) << name;
    EXPECT_EQ(ordinal, 12345) << name;
  }
}

TEST(VenueTest, LookupByNameAndOrdinal) {
  std::vector<Floor> floors(3);
  const char* names[] = {"B1", "F1", "F2"};
  for (int i = 0; i < 3; ++i) {
    floors[i].name = names[i];
    ASSERT_TRUE(FloorOrdinalFromName(floors[i].name, &floors[i].ordinal));
  }
  const Venue venue("site2", 7, std::move(floors));
  EXPECT_EQ(venue.id(), "site2");
  EXPECT_EQ(venue.version(), 7);
  ASSERT_NE(venue.FindFloorByName("F1"), nullptr);
  EXPECT_EQ(venue.FindFloorByName("F1")->ordinal, 0);
  ASSERT_NE(venue.FindFloorByOrdinal(-1), nullptr);
  EXPECT_EQ(venue.FindFloorByOrdinal(-1)->name, "B1");
  EXPECT_EQ(venue.FindFloorByOrdinal(1)->name, "F2");
  EXPECT_EQ(venue.FindFloorByName("F3"), nullptr);
  EXPECT_EQ(venue.FindFloorByOrdinal(5), nullptr);
}

}  // namespace
}  // namespace xins::engine
