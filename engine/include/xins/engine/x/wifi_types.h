// WiFi and iBeacon value types for the X-signal component (XINS "X Signals
// and Landmark Detection").
//
// A scan is what the phone reports in one go: a timestamp and, per heard
// transmitter, its compact id, RSSI, frequency and age (scan time minus the
// OS's last-seen time: Android returns cached results that can be seconds
// old, i.e. measured somewhere else on the walk).
//
// Transmitter ids (ApId) are 64-bit:
//  - a WiFi BSSID "aa:bb:cc:dd:ee:ff" is its 48-bit MAC value (bits 0..47),
//    so ids are < 2^48 (ParseMac / FormatMac);
//  - an iBeacon gets a synthetic id with bit 63 set and bits 0..62 a FNV-1a 64
//    hash of the normalised uuid (hex digits only, lower case), major, minor
//    and, when the sighting gives one, the advertiser's MAC (BeaconId). The
//    MAC is part of the key because (uuid, major, minor) is not unique in the
//    field: one key in the ILC site2 data is 277 advertisers, and keyed
//    without the MAC their heat maps would mix into one. Beacons therefore
//    live in the same heat-map model and likelihoods as the APs, never collide
//    with a MAC, and collide with each other with probability ~n^2 / 2^64.
// Beacon entries carry frequency_mhz = 0 (BLE).
//
// Plain value structs; no I/O.
#ifndef XINS_ENGINE_X_WIFI_TYPES_H_
#define XINS_ENGINE_X_WIFI_TYPES_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace xins::engine {

using ApId = uint64_t;

// Bit 63 marks synthetic iBeacon ids.
inline constexpr ApId kBeaconIdBit = ApId{1} << 63;

// Parses "aa:bb:cc:dd:ee:ff" (also '-' separators, either case) into its
// 48-bit value. Returns false (and leaves *id alone) on anything else.
bool ParseMac(std::string_view mac, ApId* id);
// Inverse of ParseMac for ids < 2^48: lower-case, ':'-separated. Beacon ids
// are formatted as "beacon:" followed by 16 hex digits.
std::string FormatMac(ApId id);
// Synthetic id of an iBeacon; see the file comment. Deterministic. `mac` is the
// advertiser's address ("aa:bb:cc:dd:ee:ff", either case); empty or
// unparsable falls back to the key (uuid, major, minor) alone.
ApId BeaconId(std::string_view uuid, uint32_t major, uint32_t minor, std::string_view mac = {});
inline bool IsBeaconId(ApId id) { return (id & kBeaconIdBit) != 0; }

// One transmitter in a scan.
struct WifiEntry {
  ApId id = 0;
  float rssi_dbm = 0.0f;
  int32_t frequency_mhz = 0;  // 0 for BLE beacons.
  int32_t age_ms = 0;         // Scan time - last seen; >= 0.
};

// Weight of an entry of age `age_ms` (negative counts as 0): 1 up to
// fresh_ms, falling linearly to 0 at max_ms (> fresh_ms), 0 beyond. Heat maps
// and likelihoods both discount cached entries with it.
inline double StalenessWeight(int32_t age_ms, int32_t fresh_ms, int32_t max_ms) {
  if (age_ms <= fresh_ms) return 1.0;
  if (age_ms >= max_ms) return 0.0;
  return static_cast<double>(max_ms - age_ms) / static_cast<double>(max_ms - fresh_ms);
}

// One scan (WiFi, beacons, or both merged).
struct WifiScan {
  int64_t t_us = 0;
  std::vector<WifiEntry> entries;
};

// A survey fingerprint: a scan at a known position on a floor.
struct Fingerprint {
  int floor_index = 0;  // Index into the floor list given to the builder.
  double x_m = 0.0;     // Floor frame, meters (x east, y north).
  double y_m = 0.0;
  // 1-sigma uncertainty of the position (e.g. from interpolating between
  // waypoints). Widens the fingerprint's kernel; see wifi_model.h.
  double position_sigma_m = 0.0;
  WifiScan scan;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_X_WIFI_TYPES_H_
