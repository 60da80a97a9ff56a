// Protobuf -> engine conversion of Locator batches (server/src/convert.cc): the limits, the
// per-entry warnings and the iBeacon keys, with no server and no socket.
#include "xins/server/convert.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "xins/engine/x/wifi_types.h"

namespace xins::server {
namespace {

v1::WifiAp* AddAp(v1::WifiScan* scan, const std::string& bssid, int rssi) {
  v1::WifiAp* ap = scan->add_aps();
  ap->set_bssid(bssid);
  ap->set_rssi_dbm(rssi);
  return ap;
}

TEST(ConvertTest, ABatchOverASampleLimitIsResourceExhaustedNamingIt) {
  v1::SensorBatch batch;
  BatchLimits limits;
  limits.max_samples_per_stream = 3;
  for (int i = 0; i < 4; ++i) batch.add_accelerometer()->set_t_us(1000 * (i + 1));
  engine::SensorBatchInput out;
  std::vector<v1::TrackWarning> warnings;
  const absl::Status st = ToEngineBatch(batch, limits, &out, &warnings);
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(st.message().find("3"), absl::string_view::npos) << st.message();
}

TEST(ConvertTest, SamplesWithinTheLimitsAreConvertedInOrder) {
  v1::SensorBatch batch;
  batch.set_seq(7);
  for (int i = 0; i < 3; ++i) {
    v1::Vector3Sample* s = batch.add_accelerometer();
    s->set_t_us(1000 * (i + 1));
    s->set_z(9.81f);
  }
  engine::SensorBatchInput out;
  std::vector<v1::TrackWarning> warnings;
  ASSERT_TRUE(ToEngineBatch(batch, BatchLimits(), &out, &warnings).ok());
  EXPECT_EQ(out.seq, 7u);
  ASSERT_EQ(out.accelerometer.size(), 3u);
  EXPECT_EQ(out.accelerometer[2].t_us, 3000);
  EXPECT_NEAR(out.accelerometer[0].v.z(), 9.81, 1e-5);
}

TEST(ConvertTest, AnUnparseableBssidIsDroppedAndTheRestOfTheScanKept) {
  v1::WifiScan wifi;
  wifi.set_t_us(5'000'000);
  AddAp(&wifi, "aa:bb:cc:dd:ee:01", -60);
  AddAp(&wifi, "not a mac", -50);
  AddAp(&wifi, "aa:bb:cc:dd:ee:02", -70);
  engine::WifiScan scan;
  const int dropped = ToEngineScan(wifi, {}, &scan);
  EXPECT_EQ(dropped, 1);
  ASSERT_EQ(scan.entries.size(), 2u);
  EXPECT_NE(scan.entries[0].id, scan.entries[1].id);
  EXPECT_FLOAT_EQ(scan.entries[1].rssi_dbm, -70.0f);
}

TEST(ConvertTest, BeaconsUnderOneUuidMajorMinorAreToldApartByTheirMac) {
  v1::WifiScan wifi;
  wifi.set_t_us(5'000'000);
  google::protobuf::RepeatedPtrField<v1::BeaconSighting> beacons;
  for (const char* mac : {"c0:00:00:00:00:01", "c0:00:00:00:00:02", "c0:00:00:00:00:01"}) {
    v1::BeaconSighting* b = beacons.Add();
    b->set_t_us(5'000'000);
    b->set_uuid("fda50693-a4e2-4fb1-afcf-c6eb07647825");
    b->set_major(10073);
    b->set_minor(61418);
    b->set_rssi_dbm(-80);
    b->set_mac(mac);
  }
  engine::WifiScan scan;
  EXPECT_EQ(ToEngineScan(wifi, beacons, &scan), 0);
  ASSERT_EQ(scan.entries.size(), 3u);
  for (const engine::WifiEntry& e : scan.entries) EXPECT_TRUE(engine::IsBeaconId(e.id));
  EXPECT_NE(scan.entries[0].id, scan.entries[1].id);
  EXPECT_EQ(scan.entries[0].id, scan.entries[2].id);
}

TEST(ConvertTest, GpsAndPeerFixesAreDroppedWithAWarningNotSilently) {
  v1::SensorBatch batch;
  batch.set_seq(3);
  batch.add_gps()->set_t_us(1000);
  batch.add_gps()->set_t_us(2000);
  batch.add_peers()->set_t_us(1500);
  engine::SensorBatchInput out;
  std::vector<v1::TrackWarning> warnings;
  ASSERT_TRUE(ToEngineBatch(batch, BatchLimits(), &out, &warnings).ok());
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_EQ(warnings[0].reason(), v1::TrackWarning::REASON_UNSUPPORTED);
  EXPECT_EQ(warnings[0].stream(), "gps");
  EXPECT_EQ(warnings[0].count(), 2);
  EXPECT_EQ(warnings[0].batch_seq(), 3u);
  EXPECT_EQ(warnings[1].stream(), "peers");
  EXPECT_EQ(warnings[1].count(), 1);
}

TEST(ConvertTest, AnUnspecifiedModeIsTheFullPipeline) {
  EXPECT_EQ(ToEngineMode(v1::TRACK_MODE_UNSPECIFIED), engine::TrackMode::kFull);
  EXPECT_EQ(ToEngineMode(v1::TRACK_MODE_WIFI_ONLY), engine::TrackMode::kWifiOnly);
  EXPECT_EQ(ToEngineMode(v1::TRACK_MODE_PDR_ONLY), engine::TrackMode::kPdrOnly);
}

}  // namespace
}  // namespace xins::server
