// An in-process server's options for a test (its own directory, token file, free ports), and a
// localisable test venue for client tests against it: "mall", one 20 m x
// 20 m floor F1 with a synthetic WiFi survey (four corner APs, log-distance path loss,
// fingerprints on a 2 m grid), published as version 1; and batches of a phone lying still that
// hear those APs at (5, 5).
#ifndef XINS_TESTS_CLIENTS_SQUARE_VENUE_H_
#define XINS_TESTS_CLIENTS_SQUARE_VENUE_H_

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "xins/server/options.h"
#include "xins/v1/admin.grpc.pb.h"
#include "xins/v1/locator.pb.h"

namespace xins::testing_venue {

constexpr int64_t kT0 = 1'700'000'000'000'000;

// Options of a server keeping its store and token in `dir` (emptied first), on free ports.
inline server::ServerOptions TestServerOptions(const std::string& dir, const std::string& token) {
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/token") << token << "\n";
  server::ServerOptions o;
  o.db_path = dir + "/xins.db";
  o.admin_token_file = dir + "/token";
  o.grpc_listen = "127.0.0.1:0";
  o.http_listen = "127.0.0.1:0";
  o.worker_threads = 2;
  o.shutdown_grace_s = 1;
  return o;
}

// Four APs near the corners of a 20 m x 20 m floor; RSSI by log-distance path loss.
inline const std::vector<std::pair<std::string, std::pair<double, double>>> kAps = {
    {"02:00:00:00:00:01", {1, 1}},
    {"02:00:00:00:00:02", {19, 1}},
    {"02:00:00:00:00:03", {19, 19}},
    {"02:00:00:00:00:04", {1, 19}}};

inline v1::WifiScan Scan(double x, double y, int64_t t_us) {
  v1::WifiScan scan;
  scan.set_t_us(t_us);
  for (const auto& [bssid, xy] : kAps) {
    auto* ap = scan.add_aps();
    ap->set_bssid(bssid);
    const double d = std::max(1.0, std::hypot(x - xy.first, y - xy.second));
    ap->set_rssi_dbm(static_cast<int>(std::lround(-35 - 25 * std::log10(d))));
    ap->set_frequency_mhz(2437);
  }
  return scan;
}

inline v1::SensorBatch Batch(uint64_t seq, bool wifi = true, double x = 5, double y = 5) {
  v1::SensorBatch b;
  b.set_seq(seq);
  const int64_t t = kT0 + static_cast<int64_t>(seq - 1) * 200'000;
  for (int i = 0; i < 10; ++i) {
    auto* a = b.add_accelerometer();
    a->set_t_us(t + i * 20'000);
    a->set_z(9.81f);
    auto* g = b.add_gyroscope();
    g->set_t_us(t + i * 20'000);
  }
  if (wifi) *b.add_wifi() = Scan(x, y, t + 199'000);
  return b;
}

inline void SeedSquareVenue(int grpc_port, const std::string& token) {
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(grpc_port),
                                     grpc::InsecureChannelCredentials());
  auto admin = v1::MapAdmin::NewStub(channel);
  auto call = [&](auto method, const auto& req, auto* resp) {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer " + token);
    grpc::Status st = (admin.get()->*method)(&ctx, req, resp);
    ASSERT_TRUE(st.ok()) << st.error_message();
  };
  v1::CreateVenueRequest cv;
  cv.mutable_venue()->set_id("mall");
  cv.mutable_venue()->set_name("Mall");
  v1::Venue venue;
  call(&v1::MapAdmin::Stub::CreateVenue, cv, &venue);
  v1::PutFloorRequest pf;
  pf.mutable_floor()->set_venue_id("mall");
  pf.mutable_floor()->set_name("F1");
  pf.mutable_floor()->set_geojson(
      R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{"type":"floor"},
      "geometry":{"type":"Polygon","coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}}]})");
  pf.mutable_floor()->mutable_extent()->set_width_m(20);
  pf.mutable_floor()->mutable_extent()->set_height_m(20);
  v1::Floor floor;
  call(&v1::MapAdmin::Stub::PutFloor, pf, &floor);

  grpc::ClientContext ctx;
  ctx.AddMetadata("authorization", "Bearer " + token);
  v1::UploadSurveyResponse uploaded;
  auto writer = admin->UploadSurvey(&ctx, &uploaded);
  v1::UploadSurveyRequest header;
  header.mutable_header()->set_venue_id("mall");
  header.mutable_header()->set_source("synthetic");
  ASSERT_TRUE(writer->Write(header));
  v1::UploadSurveyRequest chunk;
  int64_t t = kT0;
  for (int x = 1; x < 20; x += 2) {
    for (int y = 1; y < 20; y += 2) {
      for (int k = 0; k < 2; ++k) {
        auto* fp = chunk.mutable_chunk()->add_fingerprints();
        fp->set_floor("F1");
        fp->set_x_m(x);
        fp->set_y_m(y);
        fp->set_position_sigma_m(0.5);
        *fp->mutable_wifi() = Scan(x, y, t += 1'000'000);
      }
    }
  }
  ASSERT_TRUE(writer->Write(chunk));
  ASSERT_TRUE(writer->WritesDone());
  grpc::Status st = writer->Finish();
  ASSERT_TRUE(st.ok()) << st.error_message();
  v1::PublishRequest pub;
  pub.set_venue_id("mall");
  v1::MapVersion published;
  call(&v1::MapAdmin::Stub::Publish, pub, &published);
}


}  // namespace xins::testing_venue

#endif  // XINS_TESTS_CLIENTS_SQUARE_VENUE_H_
