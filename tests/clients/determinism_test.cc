// Issue 5's determinism: the same batches with the same seed give the same estimates through
// the library (engine::SessionEngine in-process, on the map store's snapshot of the published
// version) and through the service (the in-process server over a real socket, via TrackClient).
#include <gtest/gtest.h>

#include <filesystem>

#include "square_venue.h"
#include "xins/client/track_client.h"
#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"
#include "xins/server/convert.h"
#include "xins/server/locator_core.h"
#include "xins/server/server.h"

namespace xins {
namespace {

constexpr char kToken[] = "determinism-test-token-0123456789";

// A walk of 150 batches (30 s): scans every second from points along a loop of the floor.
std::vector<v1::SensorBatch> Walk() {
  std::vector<v1::SensorBatch> out;
  for (uint64_t seq = 1; seq <= 150; ++seq) {
    const double a = seq * 0.04;
    out.push_back(testing_venue::Batch(seq, seq % 5 == 0, 10 + 6 * std::cos(a), 10 + 6 * std::sin(a)));
  }
  return out;
}

std::vector<std::string> ThroughTheService(int port, const v1::TrackStart& start,
                                           const std::vector<v1::SensorBatch>& walk) {
  std::vector<std::string> got;
  std::mutex mu;
  client::TrackClient::Callbacks cb;
  cb.on_estimate = [&](const v1::TrackEstimate& e) {
    if (e.revised()) return;  // the library's Process gives the live estimates alone here
    std::lock_guard<std::mutex> lock(mu);
    got.push_back(e.estimate().SerializeAsString());
  };
  grpc::Status st;
  auto c = client::TrackClient::Start(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()),
      start, cb, &st);
  EXPECT_TRUE(c) << st.error_message();
  if (!c) return got;
  for (const auto& b : walk) EXPECT_TRUE(c->Send(b).ok());
  st = c->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
  return got;
}

std::vector<std::string> ThroughTheLibrary(const std::string& db, const v1::TrackStart& start,
                                           const std::vector<v1::SensorBatch>& walk) {
  std::vector<std::string> got;
  auto store = mapstore::Store::Open(db);
  EXPECT_TRUE(store.ok()) << store.status();
  if (!store.ok()) return got;
  mapstore::VenueCache cache(store->get(), mapstore::SnapshotOptions());
  auto venue = cache.Get(start.venue_id(), 1);
  EXPECT_TRUE(venue.ok()) << venue.status();
  if (!venue.ok()) return got;
  auto options = server::EngineOptionsFor(start, **venue, store->get());
  EXPECT_TRUE(options.ok()) << options.status();
  if (!options.ok()) return got;
  engine::SessionEngine session(*venue, *options);
  for (const auto& b : walk) {
    engine::SensorBatchInput input;
    std::vector<v1::TrackWarning> warnings;
    EXPECT_TRUE(server::ToEngineBatch(b, server::BatchLimits{}, &input, &warnings).ok());
    std::vector<engine::SessionEstimate> estimates;
    std::vector<engine::Warning> engine_warnings;
    session.Process(input, &estimates, &engine_warnings);
    for (const auto& e : estimates) {
      v1::Estimate proto;
      server::ToProtoEstimate(e, **venue, &proto);
      got.push_back(proto.SerializeAsString());
    }
  }
  return got;
}

TEST(Determinism, TheSameSeedGivesTheSameEstimatesThroughTheLibraryAndTheService) {
  const std::string dir = ::testing::TempDir() + "/determinism_test";
  const server::ServerOptions o = testing_venue::TestServerOptions(dir, kToken);
  auto server = server::Server::Start(o);
  ASSERT_TRUE(server.ok()) << server.status();
  testing_venue::SeedSquareVenue((*server)->grpc_port(), kToken);

  v1::TrackStart start;
  start.set_venue_id("mall");
  start.set_device_id("determinism-phone");  // no device model: no stored RSSI offset in play
  start.mutable_options()->set_mode(v1::TRACK_MODE_FULL);
  start.mutable_options()->set_seed(20261213);
  const std::vector<v1::SensorBatch> walk = Walk();

  const auto library = ThroughTheLibrary(o.db_path, start, walk);
  const auto service = ThroughTheService((*server)->grpc_port(), start, walk);
  // A session stores what it learnt about its device (the quasi-static calibration sets the
  // walk's standing still gave), and the next session of that device starts from it: the
  // repeat is another phone, so that it starts from the same (empty) device state.
  v1::TrackStart again = start;
  again.set_device_id("determinism-phone-2");
  const auto service_again = ThroughTheService((*server)->grpc_port(), again, walk);
  ASSERT_GT(library.size(), 100u);
  EXPECT_EQ(service.size(), library.size());
  for (size_t i = 0; i < std::min(service.size(), library.size()); ++i) {
    ASSERT_EQ(service[i], library[i]) << "estimate " << i << " differs";
  }
  EXPECT_EQ(service_again, service);

  // And a different seed gives different estimates (the comparison can fail).
  start.mutable_options()->set_seed(7);
  EXPECT_NE(ThroughTheService((*server)->grpc_port(), start, walk), service);
  (*server)->Shutdown();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace xins
