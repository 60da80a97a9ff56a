#include "xins/client/ilc_trace.h"

#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <system_error>

#include "absl/strings/str_cat.h"

namespace xins::client {
namespace {

constexpr int kChunkBytes = 1 << 16;

std::vector<std::string_view> SplitTabs(std::string_view line) {
  std::vector<std::string_view> fields;
  size_t start = 0;
  while (true) {
    const size_t tab = line.find('\t', start);
    if (tab == std::string_view::npos) {
      fields.push_back(line.substr(start));
      break;
    }
    fields.push_back(line.substr(start, tab - start));
    start = tab + 1;
  }
  return fields;
}

std::string Quote(std::string_view s) {
  std::string out = "'";
  out.append(s.substr(0, 40));
  if (s.size() > 40) out += "...";
  out += "'";
  return out;
}

// Parses the whole field as a double (accepts nan / inf, case-insensitive).
bool ParseDouble(std::string_view s, double* out) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, *out);
  if (r.ec == std::errc::result_out_of_range) {
    // Out-of-range magnitudes: keep as +-inf or 0 rather than failing.
    *out = std::strtod(std::string(s).c_str(), nullptr);
    return true;
  }
  return r.ec == std::errc() && r.ptr == end;
}

bool ParseInt64(std::string_view s, int64_t* out) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, *out);
  return r.ec == std::errc() && r.ptr == end;
}

// Integer fields that some writers print as "-48.0".
bool ParseIntLoose(std::string_view s, int* out) {
  int64_t v = 0;
  if (ParseInt64(s, &v) && v >= INT32_MIN && v <= INT32_MAX) {
    *out = static_cast<int>(v);
    return true;
  }
  double d = 0.0;
  if (ParseDouble(s, &d) && std::isfinite(d) && std::abs(d) < 2e9) {
    *out = static_cast<int>(std::lround(d));
    return true;
  }
  return false;
}

absl::Status FieldError(std::string_view type, int index, std::string_view s,
                        const char* what) {
  return absl::InvalidArgumentError(std::string(type) + " field " +
                                    std::to_string(index) + " " + Quote(s) +
                                    " is not " + what);
}

// Parses fields[first .. first+n) as doubles into out.
absl::Status Doubles(const std::vector<std::string_view>& f,
                     std::string_view type, size_t first, int n, double* out,
                     Trace* trace) {
  if (f.size() < first + n) {
    return absl::InvalidArgumentError(
        std::string(type) + " needs " + std::to_string(first + n) +
        " fields, got " + std::to_string(f.size()));
  }
  for (int i = 0; i < n; ++i) {
    if (!ParseDouble(f[first + i], &out[i])) {
      return FieldError(type, static_cast<int>(first + i), f[first + i],
                        "a number");
    }
    if (!std::isfinite(out[i])) ++trace->non_finite_values;
  }
  return absl::OkStatus();
}

int OptionalAccuracy(const std::vector<std::string_view>& f, size_t index) {
  int a = kNoAccuracy;
  if (f.size() > index && ParseIntLoose(f[index], &a)) return a;
  return kNoAccuracy;
}

void ParseHeaderLine(std::string_view line, TraceHeader* h) {
  // "#\tkey:value\tkey:value..."
  line.remove_prefix(1);
  while (!line.empty() && (line.front() == '\t' || line.front() == ' ')) {
    line.remove_prefix(1);
  }
  // More carriage returns than the line end's one: a kept line ending in one would lose it
  // when read back (the reader takes one off every line), so none is kept.
  while (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.empty()) return;
  // A line is the writer's (startTime, endTime, the SiteID line, the Brand line) or kept
  // verbatim, never both: a kept line sets no field, so what is written reads back the same.
  std::vector<std::pair<std::string_view, std::string_view>> fields;  // key, value
  for (std::string_view kv : SplitTabs(line)) {
    const size_t colon = kv.find(':');
    fields.emplace_back(kv.substr(0, colon), colon == std::string_view::npos
                                                 ? std::string_view()
                                                 : kv.substr(colon + 1));
  }
  bool known = false;
  for (const auto& [key, value] : fields) {
    int64_t t = 0;
    if (((key == "startTime" || key == "endTime") && ParseInt64(value, &t)) || key == "SiteID" ||
        key == "Brand") {
      known = true;
    }
  }
  if (!known) {
    // Lines the writer cannot regenerate (sensor descriptions, VersionName).
    h->extra_lines.emplace_back(line);
    return;
  }
  for (const auto& [key, value] : fields) {
    int64_t t = 0;
    if (key == "startTime" && ParseInt64(value, &t)) {
      h->has_start_time = true;
      h->start_time_ms = t;
    } else if (key == "endTime" && ParseInt64(value, &t)) {
      h->has_end_time = true;
      h->end_time_ms = t;
    } else if (key == "SiteID") {
      h->site_id = std::string(value);
    } else if (key == "SiteName") {
      h->site_name = std::string(value);
    } else if (key == "FloorId") {
      h->floor_id = std::string(value);
    } else if (key == "FloorName") {
      h->floor_name = std::string(value);
    } else if (key == "Brand") {
      h->brand = std::string(value);
    } else if (key == "Model") {
      h->model = std::string(value);
    } else if (key == "AndroidName") {
      h->android_name = std::string(value);
    } else if (key == "APILevel") {
      h->api_level = std::string(value);
    }
  }
}

void AddWifi(Trace* trace, int64_t t, WifiEntry entry,
             std::map<int64_t, size_t>* index) {
  if (index != nullptr) {
    auto it = index->find(t);
    if (it != index->end()) {
      trace->wifi[it->second].entries.push_back(std::move(entry));
      return;
    }
    (*index)[t] = trace->wifi.size();
  } else if (!trace->wifi.empty() && trace->wifi.back().t_ms == t) {
    trace->wifi.back().entries.push_back(std::move(entry));
    return;
  }
  trace->wifi.push_back(WifiScan{t, {std::move(entry)}});
}

// One data line of a trace, split into its tab-separated fields.
struct TraceLine {
  std::vector<std::string_view> f;  // All fields; f[0] is the timestamp, f[1] the type.
  int64_t t = 0;                    // f[0] parsed (unix ms).
  std::string_view type;            // f[1].
};

// Parses a TYPE_ACCELEROMETER / TYPE_GYROSCOPE / TYPE_MAGNETIC_FIELD line into trace.
absl::Status ParseVector3Line(const TraceLine& l, Trace* trace) {
  double d[7];
  if (auto st = Doubles(l.f, l.type, 2, 3, d, trace); !st.ok()) return st;
  TraceVector3 s{l.t, Eigen::Vector3d(d[0], d[1], d[2]), OptionalAccuracy(l.f, 5)};
  if (l.type == "TYPE_ACCELEROMETER") {
    trace->accelerometer.push_back(s);
  } else if (l.type == "TYPE_GYROSCOPE") {
    trace->gyroscope.push_back(s);
  } else {
    trace->magnetic_field.push_back(s);
  }
  return absl::OkStatus();
}

// Parses a TYPE_*_UNCALIBRATED line (value and bias) into trace.
absl::Status ParseUncalibratedLine(const TraceLine& l, Trace* trace) {
  double d[7];
  if (auto st = Doubles(l.f, l.type, 2, 6, d, trace); !st.ok()) return st;
  TraceUncalibrated s{l.t, Eigen::Vector3d(d[0], d[1], d[2]),
                      Eigen::Vector3d(d[3], d[4], d[5]), OptionalAccuracy(l.f, 8)};
  if (l.type == "TYPE_ACCELEROMETER_UNCALIBRATED") {
    trace->accelerometer_uncalibrated.push_back(s);
  } else if (l.type == "TYPE_GYROSCOPE_UNCALIBRATED") {
    trace->gyroscope_uncalibrated.push_back(s);
  } else {
    trace->magnetic_field_uncalibrated.push_back(s);
  }
  return absl::OkStatus();
}

// Parses a TYPE_ROTATION_VECTOR line (x y z [w] [accuracy]) into trace.
absl::Status ParseRotationVectorLine(const TraceLine& l, Trace* trace) {
  const std::vector<std::string_view>& f = l.f;
  double d[7];
  if (auto st = Doubles(f, l.type, 2, 3, d, trace); !st.ok()) return st;
  TraceRotationVector r;
  r.t_ms = l.t;
  r.x = d[0];
  r.y = d[1];
  r.z = d[2];
  // 4 values: x y z accuracy (ILC); 5 or more: x y z w accuracy. A 4th
  // value that is not an integer in [0, 3] is taken as w.
  int acc = kNoAccuracy;
  double w = 0.0;
  if (f.size() >= 7 && ParseDouble(f[5], &w)) {
    r.w = w;
    r.has_w = true;
    r.accuracy = OptionalAccuracy(f, 6);
  } else if (f.size() == 6) {
    int64_t a = 0;
    if (ParseInt64(f[5], &a) && a >= -1 && a <= 3) {
      acc = static_cast<int>(a);
    } else if (ParseDouble(f[5], &w)) {
      r.w = w;
      r.has_w = true;
    } else {
      return FieldError(l.type, 5, f[5], "an accuracy or w");
    }
    r.accuracy = acc;
  }
  if (!r.has_w) {
    const double n2 = r.x * r.x + r.y * r.y + r.z * r.z;
    r.w = std::sqrt(std::max(0.0, 1.0 - n2));  // NaN propagates.
    if (std::isnan(n2)) r.w = n2;
  }
  if (r.has_w && !std::isfinite(r.w)) ++trace->non_finite_values;
  trace->rotation_vector.push_back(r);
  return absl::OkStatus();
}

// Parses a TYPE_WIFI line (ssid bssid rssi frequency last_seen) into trace's scans.
absl::Status ParseWifiLine(const TraceLine& l, Trace* trace,
                           std::map<int64_t, size_t>* wifi_index) {
  const std::vector<std::string_view>& f = l.f;
  if (f.size() < 6) {
    return absl::InvalidArgumentError(
        "TYPE_WIFI needs ssid bssid rssi frequency "
        "last_seen, got " +
        std::to_string(f.size()) + " fields");
  }
  const size_t n = f.size();
  WifiEntry e;
  if (!ParseInt64(f[n - 1], &e.last_seen_ms)) {
    return FieldError(l.type, static_cast<int>(n - 1), f[n - 1], "an integer (unix ms)");
  }
  if (!ParseIntLoose(f[n - 2], &e.frequency_mhz)) {
    return FieldError(l.type, static_cast<int>(n - 2), f[n - 2], "a frequency (MHz)");
  }
  if (!ParseIntLoose(f[n - 3], &e.rssi_dbm)) {
    return FieldError(l.type, static_cast<int>(n - 3), f[n - 3], "an RSSI (dBm)");
  }
  e.bssid = std::string(f[n - 4]);
  // Everything between the type and the bssid is the SSID (tabs in an
  // SSID, if a writer ever let one through, are restored).
  for (size_t i = 2; i + 4 < n; ++i) {
    if (i > 2) e.ssid += '\t';
    e.ssid.append(f[i]);
  }
  AddWifi(trace, l.t, std::move(e), wifi_index);
  return absl::OkStatus();
}

// Parses a TYPE_BEACON line (uuid major minor tx_power rssi distance mac unix_ms) into trace.
absl::Status ParseBeaconLine(const TraceLine& l, Trace* trace) {
  const std::vector<std::string_view>& f = l.f;
  const std::string_view type = l.type;
  if (f.size() < 10) {
    return absl::InvalidArgumentError(
        "TYPE_BEACON needs uuid major minor tx_power rssi distance mac "
        "unix_ms, got " +
        std::to_string(f.size()) + " fields");
  }
  BeaconReading b;
  b.t_ms = l.t;
  b.uuid = std::string(f[2]);
  if (!ParseIntLoose(f[3], &b.major)) return FieldError(type, 3, f[3], "an integer");
  if (!ParseIntLoose(f[4], &b.minor)) return FieldError(type, 4, f[4], "an integer");
  if (!ParseIntLoose(f[5], &b.tx_power_dbm)) return FieldError(type, 5, f[5], "an integer");
  if (!ParseIntLoose(f[6], &b.rssi_dbm)) return FieldError(type, 6, f[6], "an integer");
  if (!ParseDouble(f[7], &b.distance_m)) return FieldError(type, 7, f[7], "a number");
  if (!std::isfinite(b.distance_m)) ++trace->non_finite_values;
  b.mac = std::string(f[8]);
  if (!ParseInt64(f[9], &b.beacon_t_ms)) return FieldError(type, 9, f[9], "an integer");
  trace->beacons.push_back(std::move(b));
  return absl::OkStatus();
}

// Parses one trace line (header, sensor reading or unknown type) into trace.
absl::Status ParseLineImpl(std::string_view line, Trace* trace,
                           std::map<int64_t, size_t>* wifi_index) {
  if (line.empty()) return absl::OkStatus();
  if (line.front() == '#') {
    ParseHeaderLine(line, &trace->header);
    return absl::OkStatus();
  }
  TraceLine l;
  l.f = SplitTabs(line);
  if (l.f.size() < 2) {
    return absl::InvalidArgumentError("no tab-separated TYPE column in " +
                                      Quote(line));
  }
  if (!ParseInt64(l.f[0], &l.t)) {
    return absl::InvalidArgumentError("timestamp " + Quote(l.f[0]) +
                                      " is not an integer (unix ms)");
  }
  l.type = l.f[1];
  const std::string_view type = l.type;
  if (type == "TYPE_ACCELEROMETER" || type == "TYPE_GYROSCOPE" ||
      type == "TYPE_MAGNETIC_FIELD") {
    return ParseVector3Line(l, trace);
  }
  if (type == "TYPE_ACCELEROMETER_UNCALIBRATED" ||
      type == "TYPE_GYROSCOPE_UNCALIBRATED" ||
      type == "TYPE_MAGNETIC_FIELD_UNCALIBRATED") {
    return ParseUncalibratedLine(l, trace);
  }
  if (type == "TYPE_ROTATION_VECTOR") return ParseRotationVectorLine(l, trace);
  double d[7];
  if (type == "TYPE_PRESSURE") {
    if (auto st = Doubles(l.f, type, 2, 1, d, trace); !st.ok()) return st;
    trace->pressure.push_back(TracePressure{l.t, d[0]});
    return absl::OkStatus();
  }
  if (type == "TYPE_WIFI") return ParseWifiLine(l, trace, wifi_index);
  if (type == "TYPE_BEACON") return ParseBeaconLine(l, trace);
  if (type == "TYPE_WAYPOINT") {
    if (auto st = Doubles(l.f, type, 2, 2, d, trace); !st.ok()) return st;
    trace->waypoints.push_back(TraceWaypoint{l.t, d[0], d[1]});
    return absl::OkStatus();
  }
  ++trace->unknown_type_counts[std::string(type.substr(0, 64))];
  return absl::OkStatus();
}

template <typename T>
void SortByTime(std::vector<T>* v) {
  std::stable_sort(v->begin(), v->end(),
                   [](const T& a, const T& b) { return a.t_ms < b.t_ms; });
}

// Shortest round-trip representation.
void AppendDouble(std::string* out, double v) {
  char buf[64];
  if (std::isnan(v)) {
    out->append("NaN");
    return;
  }
  if (std::isinf(v)) {
    out->append(v > 0 ? "Infinity" : "-Infinity");
    return;
  }
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

void AppendTab(std::string* out) { out->push_back('\t'); }

std::string FormatVector3(int64_t t, const char* type,
                          const Eigen::Vector3d& v) {
  std::string s = std::to_string(t);
  AppendTab(&s);
  s += type;
  for (int i = 0; i < 3; ++i) {
    AppendTab(&s);
    AppendDouble(&s, v[i]);
  }
  return s;
}

void AppendAccuracy(std::string* s, int accuracy) {
  if (accuracy != kNoAccuracy) {
    AppendTab(s);
    *s += std::to_string(accuracy);
  }
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

bool ReadOptions::IsValid(std::string* why) const {
  if (max_warnings < 0) {
    if (why) *why = "max_warnings must be >= 0";
    return false;
  }
  return true;
}

int64_t Trace::NumWifiEntries() const {
  int64_t n = 0;
  for (const WifiScan& s : wifi) n += static_cast<int64_t>(s.entries.size());
  return n;
}

std::pair<int64_t, int64_t> Trace::TimeRangeMs() const {
  int64_t lo = INT64_MAX, hi = INT64_MIN;
  auto visit = [&](const auto& v) {
    for (const auto& s : v) {
      lo = std::min(lo, s.t_ms);
      hi = std::max(hi, s.t_ms);
    }
  };
  visit(accelerometer);
  visit(accelerometer_uncalibrated);
  visit(gyroscope);
  visit(gyroscope_uncalibrated);
  visit(magnetic_field);
  visit(magnetic_field_uncalibrated);
  visit(rotation_vector);
  visit(pressure);
  visit(wifi);
  visit(beacons);
  visit(waypoints);
  if (lo > hi) return {0, 0};
  return {lo, hi};
}

absl::Status ParseTraceLine(std::string_view line, Trace* trace) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // as TraceReader does
  return ParseLineImpl(line, trace, nullptr);
}

TraceReader::TraceReader(ReadOptions options, std::string source_name)
    : options_(options), source_name_(std::move(source_name)) {
  std::string why;
  if (!options_.IsValid(&why)) status_ = absl::InvalidArgumentError(why);
}

void TraceReader::Feed(std::string_view chunk) {
  if (!status_.ok()) return;
  while (!chunk.empty()) {
    const size_t nl = chunk.find('\n');
    if (nl == std::string_view::npos) {
      partial_.append(chunk);
      return;
    }
    if (partial_.empty()) {
      ProcessLine(chunk.substr(0, nl));
    } else {
      partial_.append(chunk.substr(0, nl));
      std::string line = std::move(partial_);
      partial_.clear();
      ProcessLine(line);
    }
    if (!status_.ok()) return;
    chunk.remove_prefix(nl + 1);
  }
}

void TraceReader::ProcessLine(std::string_view line) {
  ++trace_.lines;
  std::string_view trimmed = line;
  if (!trimmed.empty() && trimmed.back() == '\r') trimmed.remove_suffix(1);
  if (trimmed.empty()) return;
  // Another non-empty line follows the malformed one: it was not the last.
  if (!pending_error_.ok()) {
    status_ = pending_error_;
    return;
  }
  absl::Status st = ParseLineImpl(trimmed, &trace_, &wifi_index_);
  if (st.ok()) return;
  std::string msg = source_name_ + ":" + std::to_string(trace_.lines) + ": " +
                    std::string(st.message());
  if (options_.strict) {
    pending_error_ = absl::InvalidArgumentError(msg);
    pending_warning_ = msg;
  } else {
    ++trace_.skipped_lines;
    if (static_cast<int>(trace_.warnings.size()) < options_.max_warnings) {
      trace_.warnings.push_back(msg);
    }
  }
}

absl::StatusOr<Trace> TraceReader::Finish() {
  if (status_.ok() && !partial_.empty()) {
    std::string line = std::move(partial_);
    partial_.clear();
    // An unterminated last line of an evidently incomplete file (the gzip
    // stream ended early, or a startTime header without its endTime
    // footer) may be cut inside a number: skip it rather than trust it.
    const bool incomplete = trace_.truncated || (trace_.header.has_start_time &&
                                                 !trace_.header.has_end_time);
    if (incomplete && !line.empty() && line[0] != '#') {
      ++trace_.lines;
      if (pending_error_.ok()) {
        ++trace_.skipped_lines;
        trace_.truncated_last_line = true;
        if (static_cast<int>(trace_.warnings.size()) < options_.max_warnings) {
          trace_.warnings.push_back(
              source_name_ + ":" + std::to_string(trace_.lines) +
              ": unterminated last line of an incomplete file, skipped");
        }
      } else {
        status_ = pending_error_;  // The malformed line was not the last.
      }
    } else {
      ProcessLine(line);
    }
  }
  if (!status_.ok()) return status_;
  if (!pending_error_.ok()) {
    // The malformed line was the last one: a truncated file, not fatal.
    ++trace_.skipped_lines;
    trace_.truncated_last_line = true;
    if (static_cast<int>(trace_.warnings.size()) < options_.max_warnings) {
      trace_.warnings.push_back(pending_warning_ + " (last line, skipped)");
    }
    pending_error_ = absl::OkStatus();
  }
  if (options_.sort_by_time) {
    SortByTime(&trace_.accelerometer);
    SortByTime(&trace_.accelerometer_uncalibrated);
    SortByTime(&trace_.gyroscope);
    SortByTime(&trace_.gyroscope_uncalibrated);
    SortByTime(&trace_.magnetic_field);
    SortByTime(&trace_.magnetic_field_uncalibrated);
    SortByTime(&trace_.rotation_vector);
    SortByTime(&trace_.pressure);
    SortByTime(&trace_.wifi);
    SortByTime(&trace_.beacons);
    SortByTime(&trace_.waypoints);
  }
  status_ = absl::FailedPreconditionError("TraceReader::Finish called twice");
  return std::move(trace_);
}

absl::StatusOr<Trace> ReadTrace(const std::string& path,
                                const ReadOptions& options) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) {
      return absl::NotFoundError(path + ": no such file");
    }
    return absl::UnavailableError(path + ": " + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode))
    return absl::InvalidArgumentError(path + ": is a directory");
  gzFile gz = gzopen(path.c_str(), "rb");
  if (gz == nullptr) {
    return absl::UnavailableError(path +
                                  ": cannot open: " + std::strerror(errno));
  }
  gzbuffer(gz, kChunkBytes);
  TraceReader reader(options, path);
  std::vector<char> buf(kChunkBytes);
  while (true) {
    const int n = gzread(gz, buf.data(), static_cast<unsigned>(buf.size()));
    if (n > 0)
      reader.Feed(std::string_view(buf.data(), static_cast<size_t>(n)));
    if (n == static_cast<int>(buf.size())) continue;
    // Short read: the end, or an error.
    int err = Z_OK;
    const char* msg = gzerror(gz, &err);
    if (err == Z_BUF_ERROR || err == Z_DATA_ERROR) {
      // The stream ended early ("unexpected end of file") or is corrupt
      // from some point on: keep what decoded.
      reader.MarkTruncated();
    } else if (err != Z_OK && err != Z_STREAM_END) {
      gzclose(gz);
      return absl::DataLossError(path + ": " + (msg ? msg : "read error"));
    }
    break;
  }
  gzclose(gz);
  return reader.Finish();
}

std::string FormatTrace(const Trace& trace) {
  const TraceHeader& h = trace.header;
  std::string out;
  if (h.has_start_time)
    out += "#\tstartTime:" + std::to_string(h.start_time_ms) + "\n";
  if (!h.site_id.empty() || !h.site_name.empty() || !h.floor_id.empty() ||
      !h.floor_name.empty()) {
    out += "#\tSiteID:" + h.site_id + "\tSiteName:" + h.site_name +
           "\tFloorId:" + h.floor_id + "\tFloorName:" + h.floor_name + "\n";
  }
  if (!h.brand.empty() || !h.model.empty() || !h.android_name.empty() ||
      !h.api_level.empty()) {
    out += "#\tBrand:" + h.brand + "\tModel:" + h.model +
           "\tAndroidName:" + h.android_name + "\tAPILevel:" + h.api_level +
           "\t\n";
  }
  for (const std::string& l : h.extra_lines) out += "#\t" + l + "\n";

  struct Rec {
    int64_t t;
    int order;
    std::string text;
  };
  std::vector<Rec> recs;
  recs.reserve(trace.accelerometer.size() * 6 + trace.NumWifiEntries() + 64);
  auto add3 = [&](const std::vector<TraceVector3>& v, const char* type,
                  int order) {
    for (const auto& s : v) {
      std::string l = FormatVector3(s.t_ms, type, s.v);
      AppendAccuracy(&l, s.accuracy);
      recs.push_back({s.t_ms, order, std::move(l)});
    }
  };
  auto add6 = [&](const std::vector<TraceUncalibrated>& v, const char* type,
                  int order) {
    for (const auto& s : v) {
      std::string l = FormatVector3(s.t_ms, type, s.v);
      for (int i = 0; i < 3; ++i) {
        AppendTab(&l);
        AppendDouble(&l, s.bias[i]);
      }
      AppendAccuracy(&l, s.accuracy);
      recs.push_back({s.t_ms, order, std::move(l)});
    }
  };
  add3(trace.accelerometer, "TYPE_ACCELEROMETER", 0);
  add6(trace.accelerometer_uncalibrated, "TYPE_ACCELEROMETER_UNCALIBRATED", 1);
  add3(trace.gyroscope, "TYPE_GYROSCOPE", 2);
  add6(trace.gyroscope_uncalibrated, "TYPE_GYROSCOPE_UNCALIBRATED", 3);
  add3(trace.magnetic_field, "TYPE_MAGNETIC_FIELD", 4);
  add6(trace.magnetic_field_uncalibrated, "TYPE_MAGNETIC_FIELD_UNCALIBRATED",
       5);
  for (const auto& r : trace.rotation_vector) {
    std::string l = FormatVector3(r.t_ms, "TYPE_ROTATION_VECTOR",
                                  Eigen::Vector3d(r.x, r.y, r.z));
    if (r.has_w) {
      AppendTab(&l);
      AppendDouble(&l, r.w);
      // A 5-field line keeps w unambiguous; write the accuracy (or -1).
      AppendTab(&l);
      l += std::to_string(r.accuracy);
    } else {
      AppendAccuracy(&l, r.accuracy);
    }
    recs.push_back({r.t_ms, 6, std::move(l)});
  }
  for (const auto& p : trace.pressure) {
    std::string l = std::to_string(p.t_ms) + "\tTYPE_PRESSURE\t";
    AppendDouble(&l, p.hpa);
    recs.push_back({p.t_ms, 7, std::move(l)});
  }
  for (const auto& scan : trace.wifi) {
    for (const auto& e : scan.entries) {
      std::string l = std::to_string(scan.t_ms) + "\tTYPE_WIFI\t" + e.ssid +
                      "\t" + e.bssid + "\t" + std::to_string(e.rssi_dbm) +
                      "\t" + std::to_string(e.frequency_mhz) + "\t" +
                      std::to_string(e.last_seen_ms);
      recs.push_back({scan.t_ms, 8, std::move(l)});
    }
  }
  for (const auto& b : trace.beacons) {
    std::string l = std::to_string(b.t_ms) + "\tTYPE_BEACON\t" + b.uuid + "\t" +
                    std::to_string(b.major) + "\t" + std::to_string(b.minor) +
                    "\t" + std::to_string(b.tx_power_dbm) + "\t" +
                    std::to_string(b.rssi_dbm) + "\t";
    AppendDouble(&l, b.distance_m);
    l += "\t" + b.mac + "\t" + std::to_string(b.beacon_t_ms);
    recs.push_back({b.t_ms, 9, std::move(l)});
  }
  for (const auto& w : trace.waypoints) {
    std::string l = std::to_string(w.t_ms) + "\tTYPE_WAYPOINT\t";
    AppendDouble(&l, w.x);
    AppendTab(&l);
    AppendDouble(&l, w.y);
    recs.push_back({w.t_ms, 10, std::move(l)});
  }
  std::stable_sort(recs.begin(), recs.end(), [](const Rec& a, const Rec& b) {
    return a.t != b.t ? a.t < b.t : a.order < b.order;
  });
  size_t total = out.size();
  for (const Rec& r : recs) total += r.text.size() + 1;
  out.reserve(total + 64);
  for (const Rec& r : recs) {
    out += r.text;
    out += '\n';
  }
  if (h.has_end_time)
    out += "#\tendTime:" + std::to_string(h.end_time_ms) + "\n";
  return out;
}

absl::Status WriteTrace(const Trace& trace, const std::string& path) {
  const std::string text = FormatTrace(trace);
  if (EndsWith(path, ".gz")) {
    gzFile gz = gzopen(path.c_str(), "wb6");
    if (gz == nullptr) {
      return absl::UnavailableError(path +
                                    ": cannot create: " + std::strerror(errno));
    }
    size_t off = 0;
    while (off < text.size()) {
      const unsigned n =
          static_cast<unsigned>(std::min<size_t>(text.size() - off, 1 << 20));
      if (gzwrite(gz, text.data() + off, n) != static_cast<int>(n)) {
        int err = 0;
        std::string msg = gzerror(gz, &err);
        gzclose(gz);
        return absl::DataLossError(path + ": write failed: " + msg);
      }
      off += n;
    }
    if (gzclose(gz) != Z_OK)
      return absl::DataLossError(path + ": close failed");
    return absl::OkStatus();
  }
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) {
    return absl::UnavailableError(path +
                                  ": cannot create: " + std::strerror(errno));
  }
  const size_t n = std::fwrite(text.data(), 1, text.size(), f);
  const bool ok = n == text.size() && std::fclose(f) == 0;
  if (!ok) return absl::DataLossError(path + ": write failed");
  return absl::OkStatus();
}

std::string TraceIdFromPath(const std::string& path) {
  std::string name = path;
  const size_t slash = name.find_last_of('/');
  if (slash != std::string::npos) name = name.substr(slash + 1);
  for (const char* suffix : {".txt.gz", ".txt", ".gz"}) {
    if (EndsWith(name, suffix)) {
      name.resize(name.size() - std::strlen(suffix));
      break;
    }
  }
  return name;
}

absl::StatusOr<std::map<std::string, std::string>> ReadSplitTraces(const std::string& path,
                                                                   std::string_view role) {
  std::ifstream in(path);
  if (!in) return absl::InvalidArgumentError(absl::StrCat("cannot read split ", path));
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash);
  std::map<std::string, std::string> traces;
  std::string line;
  while (std::getline(in, line)) {
    const std::vector<std::string_view> cols = SplitTabs(line);
    if (cols.size() < 4 || (cols[2] == "trace" && cols[3] == "role")) continue;  // the header
    if (!role.empty() && cols[3] != role) continue;
    traces.emplace(std::string(cols[2]),
                   absl::StrCat(dir, "/", std::string(cols[0]), "/", std::string(cols[1]),
                                "/traces/", std::string(cols[2]), ".txt.gz"));
  }
  if (traces.empty()) {
    const std::string of_role = role.empty() ? "" : " of role '" + std::string(role) + "'";
    return absl::InvalidArgumentError(absl::StrCat(path, " lists no trace", of_role,
                                                   " (its rows: site, floor, trace id, role)"));
  }
  return traces;
}

}  // namespace xins::client
