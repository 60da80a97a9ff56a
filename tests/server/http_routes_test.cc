// The HTTP route table (server/src/http_routes.cc): what MatchRoute says of a request, with no
// server and no socket.
#include "xins/server/http_routes.h"

#include <set>
#include <string>

#include "gtest/gtest.h"

namespace xins::server {
namespace {

HttpRequest Request(const std::string& method, const std::string& path) {
  HttpRequest req;
  req.method = method;
  req.path = path;
  req.target = path;
  return req;
}

// A concrete path for a pattern: each {name} replaced by a value.
std::string Concrete(std::string pattern) {
  for (size_t open; (open = pattern.find('{')) != std::string::npos;) {
    pattern.replace(open, pattern.find('}', open) - open + 1, "x-1");
  }
  return pattern;
}

TEST(HttpRoutesTest, EveryRowMatchesItsOwnPatternAndMethod) {
  for (const auto& [method, pattern] : RouteTable()) {
    const RouteMatch m = MatchRoute(Request(method, Concrete(pattern)));
    EXPECT_EQ(m.label, pattern) << method << " " << pattern;
    EXPECT_TRUE(m.method_allowed) << method << " " << pattern;
  }
}

TEST(HttpRoutesTest, NoTwoRowsShareAMethodAndPattern) {
  std::set<std::pair<std::string, std::string>> seen;
  for (const auto& row : RouteTable()) EXPECT_TRUE(seen.insert(row).second) << row.second;
}

TEST(HttpRoutesTest, LabelsAreFixedStringsNeverIds) {
  const RouteMatch m = MatchRoute(Request("GET", "/v1/venues/mall-7/floors/F2.geojson"));
  EXPECT_EQ(m.label, "/v1/venues/{id}/floors/{floor}");
  EXPECT_EQ(MatchRoute(Request("POST", "/v1/sessions/abc/batches")).label,
            "/v1/sessions/{id}/batches");
  EXPECT_EQ(MatchRoute(Request("GET", "/v1/venues/mall/nothing")).label, "other");
  EXPECT_EQ(MatchRoute(Request("GET", "/no/such/path")).label, "other");
  EXPECT_EQ(MatchRoute(Request("GET", "/")).label, "/");
}

TEST(HttpRoutesTest, AWrongMethodIsToldTheAllowedOnesInTableOrder) {
  const RouteMatch m = MatchRoute(Request("PUT", "/v1/sessions"));
  EXPECT_FALSE(m.method_allowed);
  EXPECT_EQ(m.allowed, "GET, POST");
  EXPECT_FALSE(m.admin_only);  // POST /v1/sessions needs no token
  const RouteMatch v = MatchRoute(Request("POST", "/v1/venues/mall"));
  EXPECT_FALSE(v.method_allowed);
  EXPECT_EQ(v.allowed, "GET, PATCH, PUT, DELETE");
  EXPECT_TRUE(v.admin_only);
  EXPECT_EQ(MatchRoute(Request("DELETE", "/healthz")).allowed, "GET");
}

TEST(HttpRoutesTest, HeadIsAnsweredWhereGetIs) {
  EXPECT_TRUE(MatchRoute(Request("HEAD", "/healthz")).method_allowed);
  EXPECT_TRUE(MatchRoute(Request("HEAD", "/v1/venues/mall/floors/F1.geojson")).method_allowed);
  EXPECT_FALSE(MatchRoute(Request("HEAD", "/v1/locate")).method_allowed);
}

}  // namespace
}  // namespace xins::server
