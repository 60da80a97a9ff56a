// Indoor Location Competition 2.0 trace files: reader and writer.
//
// Format (../shared/data/ilc20/README.md): tab-separated lines
//   unix_ms  TYPE  values...
// plus '#' header lines (startTime, SiteID/SiteName/FloorId/FloorName, phone
// model, sensor descriptions) and an '#\tendTime:' footer. The types read here:
//   TYPE_ACCELEROMETER, TYPE_GYROSCOPE, TYPE_MAGNETIC_FIELD   x y z [accuracy]
//   TYPE_*_UNCALIBRATED                         x y z bx by bz [accuracy]
//   TYPE_ROTATION_VECTOR   x y z [accuracy]  or  x y z w [accuracy]
//       (Android: the unit quaternion rotating the phone frame into East-North-
//       Up, vector part x y z = sin(theta/2) * axis. The ILC files carry
//       x y z and an integer accuracy; w = sqrt(1 - x^2 - y^2 - z^2) is then
//       derived, Android's convention w >= 0.)
//   TYPE_WIFI      ssid bssid rssi frequency last_seen_unix_ms
//       All lines of one scan share the first column; they become one
//       WifiScan. The columns are taken from the END of the line (last_seen,
//       frequency, rssi, bssid) and everything between the type and the bssid
//       is the SSID, which may be empty or hold spaces.
//   TYPE_BEACON    uuid major minor tx_power rssi distance mac unix_ms
//   TYPE_WAYPOINT  x y    (ground truth, metres, x east, y north)
//   TYPE_PRESSURE  hPa    (an xins extension written by xins-sim; the ILC
//                          sample data has no barometer)
// Anything else (TYPE_DIST1, TYPE_BLUE, TYPE_BLU4, ...) is skipped and
// counted per type.
//
// Times: `t_ms` is the unix millisecond value exactly as written; t_us() is
// the same instant in microseconds (what the engine's samples use). Sensor
// lines carry SensorEvent.timestamp mapped to the system clock, WiFi and
// beacon lines the system clock; a file is not in global time order (e.g.
// waypoints are written late), so ReadTrace stable-sorts every vector by time
// unless ReadOptions::sort_by_time is false.
//
// What is an error and what is skipped (untrusted input never crashes):
//  - empty lines, '#' lines other than the known header keys: ignored
//    (unknown header lines are kept verbatim in TraceHeader::extra_lines);
//  - unknown TYPE_*: skipped, counted in Trace::unknown_type_counts;
//  - a malformed line (timestamp or a numeric field that is not a number, a
//    known type with too few fields, a line without a tab): in strict mode
//    (default) an InvalidArgument error "PATH:LINE: ..." -- EXCEPT when it is
//    the last line of the file, which is what a truncated file looks like:
//    that line is skipped and counted in skipped_lines, and
//    truncated_last_line is set. In lenient mode every malformed line is
//    skipped and counted, and the first few messages kept in `warnings`;
//  - a gzip stream that ends early (truncated .gz): not an error; what was
//    decoded is parsed, `truncated` is set;
//  - an unterminated last line (no '\n') of an evidently incomplete file
//    (truncated gzip, or a startTime header without the endTime footer) is
//    skipped even when it parses, since it may be cut inside a number;
//  - NaN and infinite values ("nan", "inf") are kept as they are and counted
//    in non_finite_values; consumers drop them;
//  - a missing file: NotFound naming the path.
#ifndef XINS_CLIENT_ILC_TRACE_H_
#define XINS_CLIENT_ILC_TRACE_H_

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace xins::client {

// Accuracy as Android reports it (0 unreliable .. 3 high); -1 when absent.
inline constexpr int kNoAccuracy = -1;

struct TraceVector3 {
  int64_t t_ms = 0;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  int accuracy = kNoAccuracy;
  int64_t t_us() const { return t_ms * 1000; }
};

// TYPE_*_UNCALIBRATED: the raw reading and the OS's bias estimate.
struct TraceUncalibrated {
  int64_t t_ms = 0;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d bias = Eigen::Vector3d::Zero();
  int accuracy = kNoAccuracy;
  int64_t t_us() const { return t_ms * 1000; }
};

// TYPE_ROTATION_VECTOR. The quaternion (w, x, y, z) rotates phone-frame
// vectors into ENU: v_enu = q * v_phone * q^-1.
struct TraceRotationVector {
  int64_t t_ms = 0;
  double x = 0.0, y = 0.0, z = 0.0;
  double w = 1.0;      // Given, or derived as sqrt(max(0, 1 - x^2-y^2-z^2)).
  bool has_w = false;  // The line carried w explicitly.
  int accuracy = kNoAccuracy;
  int64_t t_us() const { return t_ms * 1000; }
};

struct TracePressure {
  int64_t t_ms = 0;
  double hpa = 0.0;
  int64_t t_us() const { return t_ms * 1000; }
};

struct WifiEntry {
  std::string ssid;   // May be empty or contain spaces.
  std::string bssid;  // "aa:bb:cc:dd:ee:ff".
  int rssi_dbm = 0;
  int frequency_mhz = 0;
  int64_t last_seen_ms = 0;  // May be seconds older than the scan (cached).
};

struct WifiScan {
  int64_t t_ms = 0;  // The shared first column.
  std::vector<WifiEntry> entries;
  int64_t t_us() const { return t_ms * 1000; }
};

struct BeaconReading {
  int64_t t_ms = 0;
  std::string uuid;
  int major = 0, minor = 0;
  int tx_power_dbm = 0;
  int rssi_dbm = 0;
  double distance_m = 0.0;
  std::string mac;
  int64_t beacon_t_ms = 0;  // The last column.
  int64_t t_us() const { return t_ms * 1000; }
};

struct TraceWaypoint {
  int64_t t_ms = 0;
  double x = 0.0, y = 0.0;  // Metres in the floor's local frame.
  int64_t t_us() const { return t_ms * 1000; }
};

struct TraceHeader {
  bool has_start_time = false, has_end_time = false;
  int64_t start_time_ms = 0, end_time_ms = 0;
  std::string site_id, site_name, floor_id, floor_name;
  std::string brand, model, android_name, api_level;
  // Other '#' lines (sensor descriptions, VersionName, ...) without the
  // leading "#\t", in file order; the writer copies them back.
  std::vector<std::string> extra_lines;
};

struct Trace {
  TraceHeader header;
  std::vector<TraceVector3> accelerometer;
  std::vector<TraceUncalibrated> accelerometer_uncalibrated;
  std::vector<TraceVector3> gyroscope;
  std::vector<TraceUncalibrated> gyroscope_uncalibrated;
  std::vector<TraceVector3> magnetic_field;
  std::vector<TraceUncalibrated> magnetic_field_uncalibrated;
  std::vector<TraceRotationVector> rotation_vector;
  std::vector<TracePressure> pressure;
  std::vector<WifiScan> wifi;
  std::vector<BeaconReading> beacons;
  std::vector<TraceWaypoint> waypoints;

  // Bookkeeping of the reader.
  int64_t lines = 0;          // Lines seen, including '#' and empty ones.
  int64_t skipped_lines = 0;  // Malformed lines skipped (see file comment).
  bool truncated_last_line = false;  // The last line was malformed, skipped.
  bool truncated = false;            // The gzip stream ended early.
  int64_t non_finite_values = 0;     // NaN / inf numeric fields kept.
  std::map<std::string, int64_t> unknown_type_counts;
  std::vector<std::string> warnings;  // The first few, "LINE: message".

  int64_t NumWifiEntries() const;
  // The earliest and latest data-line time (0, 0 when there is none).
  std::pair<int64_t, int64_t> TimeRangeMs() const;
};

struct ReadOptions {
  bool strict = true;        // See the file comment.
  bool sort_by_time = true;  // Stable sort of every vector by t_ms.
  int max_warnings = 20;
  bool IsValid(std::string* why) const;
};

// Incremental parser: feed bytes in chunks of any size (a fuzz target can
// feed arbitrary input), then Finish. Lines are split at '\n'; a trailing
// '\r' is removed. After an error, further input is ignored and Finish
// returns that error.
class TraceReader {
 public:
  explicit TraceReader(ReadOptions options = ReadOptions(),
                       std::string source_name = "<input>");
  void Feed(std::string_view chunk);
  // Call when the input ended early (truncated gzip); sets Trace::truncated.
  void MarkTruncated() { trace_.truncated = true; }
  // Parses the last (unterminated) line, applies the truncated-last-line
  // rule, sorts, and hands over the trace. Call once.
  absl::StatusOr<Trace> Finish();
  const absl::Status& status() const { return status_; }

 private:
  void ProcessLine(std::string_view line);

  ReadOptions options_;
  std::string source_name_;
  Trace trace_;
  std::string partial_;
  absl::Status status_;
  // A malformed line is only fatal once another non-empty line follows it.
  absl::Status pending_error_;
  std::string pending_warning_;
  // Index of the scan per timestamp, to group TYPE_WIFI lines.
  std::map<int64_t, size_t> wifi_index_;
};

// Parses one line (without the newline) into `trace`. Returns
// InvalidArgument for a malformed line (message without file/line prefix),
// OK for data lines, header lines, empty lines and unknown types. WiFi lines
// join the last scan when it has the same timestamp (use TraceReader to
// group non-adjacent lines too). For fuzzing and tests.
absl::Status ParseTraceLine(std::string_view line, Trace* trace);

// Reads PATH (.txt, or gzip whatever the name: zlib reads plain files
// transparently).
absl::StatusOr<Trace> ReadTrace(const std::string& path,
                                const ReadOptions& options = ReadOptions());

// Writes the trace: header lines, then every record merged in time order
// (stable: for equal times in the order accelerometer, accelerometer_uncal,
// gyroscope, gyroscope_uncal, magnetic, magnetic_uncal, rotation vector,
// pressure, wifi, beacon, waypoint), then the endTime footer. Doubles use the
// shortest representation that reads back to the same value, so
// ReadTrace(WriteTrace(t)) == t. Gzip when the path ends in ".gz". Rotation
// vectors are written as "x y z accuracy" like the ILC files (w is derived
// on reading; pass a quaternion with w >= 0), or "x y z w accuracy" when
// has_w. Header times are written when has_*_time is set.
absl::Status WriteTrace(const Trace& trace, const std::string& path);

// The same text, in memory.
std::string FormatTrace(const Trace& trace);

// "ID" from ".../ID.txt" or ".../ID.txt.gz".
std::string TraceIdFromPath(const std::string& path);

// The traces of an ILC split file (tab-separated rows: site, floor, trace id, role; the data's
// split.tsv), those of `role` only unless it is empty: trace id -> where the data keeps its file,
// SPLIT_DIR/site/floor/traces/ID.txt.gz (not checked). A file that cannot be read, or that lists
// no trace of the role, is an error (InvalidArgument, naming both): the tools that take --split
// then refuse to run, instead of taking every trace.
absl::StatusOr<std::map<std::string, std::string>> ReadSplitTraces(const std::string& path,
                                                                   std::string_view role);

}  // namespace xins::client

#endif  // XINS_CLIENT_ILC_TRACE_H_
