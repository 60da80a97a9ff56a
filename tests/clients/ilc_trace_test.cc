#include "xins/client/ilc_trace.h"

#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace xins::client {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const std::string kSite = XINS_SHARED_DIR "/data/ilc20/site2";

// A few real traces from different floors (sorted, deterministic pick).
std::vector<std::string> RealTraces(size_t per_floor, size_t floors) {
  std::vector<std::string> out;
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(kSite)) {
    if (fs::is_directory(e.path() / "traces"))
      dirs.push_back(e.path() / "traces");
  }
  std::sort(dirs.begin(), dirs.end());
  for (size_t d = 0; d < dirs.size() && d < floors; ++d) {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dirs[d]))
      files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    for (size_t i = 0; i < files.size() && i < per_floor; ++i)
      out.push_back(files[i]);
  }
  return out;
}

// Independent reading: every line via zlib's gzgets, counted by column 2.
struct RawCounts {
  int64_t waypoints = 0, wifi_lines = 0, accel = 0, accel_uncal = 0,
          rotation = 0;
  std::set<std::string> wifi_times;
  std::string floor_name;
};

// A trace from text, fed in one piece.
absl::StatusOr<Trace> ReadText(std::string_view text) {
  TraceReader reader;
  reader.Feed(text);
  return reader.Finish();
}

RawCounts CountRaw(const std::string& path) {
  RawCounts c;
  gzFile gz = gzopen(path.c_str(), "rb");
  EXPECT_NE(gz, nullptr);
  if (gz == nullptr) return c;
  std::string line;
  char buf[8192];
  while (gzgets(gz, buf, sizeof(buf)) != nullptr) {
    line += buf;
    if (line.empty() || line.back() != '\n')
      continue;  // Long line: keep reading.
    std::istringstream in(line);
    std::string t, type;
    std::getline(in, t, '\t');
    std::getline(in, type, '\t');
    if (type.back() == '\n') type.pop_back();
    if (type == "TYPE_WAYPOINT") ++c.waypoints;
    if (type == "TYPE_WIFI") {
      ++c.wifi_lines;
      c.wifi_times.insert(t);
    }
    if (type == "TYPE_ACCELEROMETER") ++c.accel;
    if (type == "TYPE_ACCELEROMETER_UNCALIBRATED") ++c.accel_uncal;
    if (type == "TYPE_ROTATION_VECTOR") ++c.rotation;
    const size_t fn = line.find("FloorName:");
    if (line[0] == '#' && fn != std::string::npos) {
      c.floor_name = line.substr(fn + 10);
      c.floor_name = c.floor_name.substr(0, c.floor_name.find_first_of("\t\n"));
    }
    line.clear();
  }
  gzclose(gz);
  return c;
}

template <typename T>
bool SortedByTime(const std::vector<T>& v) {
  return std::is_sorted(v.begin(), v.end(),
                        [](const T& a, const T& b) { return a.t_ms < b.t_ms; });
}

fs::path TempDir() {
  const fs::path dir =
      fs::temp_directory_path() /
      ("ilc_trace_test_" +
       std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
       std::to_string(getpid()));
  fs::create_directories(dir);
  return dir;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

TEST(IlcTraceTest, RealTracesMatchAnIndependentCount) {
  const std::vector<std::string> paths = RealTraces(2, 4);
  ASSERT_GE(paths.size(), 6u);
  for (const std::string& path : paths) {
    SCOPED_TRACE(path);
    absl::StatusOr<Trace> trace = ReadTrace(path);
    ASSERT_TRUE(trace.ok()) << trace.status();
    const RawCounts raw = CountRaw(path);
    EXPECT_EQ(static_cast<int64_t>(trace->waypoints.size()), raw.waypoints);
    EXPECT_EQ(trace->NumWifiEntries(), raw.wifi_lines);
    // One scan per distinct first column.
    EXPECT_EQ(trace->wifi.size(), raw.wifi_times.size());
    EXPECT_EQ(static_cast<int64_t>(trace->accelerometer.size()), raw.accel);
    EXPECT_EQ(static_cast<int64_t>(trace->accelerometer_uncalibrated.size()),
              raw.accel_uncal);
    EXPECT_EQ(static_cast<int64_t>(trace->rotation_vector.size()),
              raw.rotation);
    EXPECT_EQ(trace->skipped_lines, 0);
    EXPECT_FALSE(trace->truncated);
    // Plausible content (README: IMU ~50 Hz, scans ~2 s, waypoints).
    EXPECT_GE(trace->waypoints.size(), 2u);
    EXPECT_GT(trace->wifi.size(), 0u);
    const auto [t0, t1] = trace->TimeRangeMs();
    const double seconds = 1e-3 * static_cast<double>(t1 - t0);
    EXPECT_GT(seconds, 1.0);
    const double rate = trace->accelerometer.size() / seconds;
    EXPECT_GT(rate, 30.0);
    EXPECT_LT(rate, 70.0);
    // Header: floor from the path, start <= data <= end.
    EXPECT_EQ(trace->header.floor_name, raw.floor_name);
    EXPECT_EQ(trace->header.floor_name,
              fs::path(path).parent_path().parent_path().filename());
    EXPECT_EQ(trace->header.model, "PBCM10");
    ASSERT_TRUE(trace->header.has_start_time && trace->header.has_end_time);
    EXPECT_LE(trace->header.start_time_ms, trace->header.end_time_ms);
    EXPECT_TRUE(trace->unknown_type_counts.count("TYPE_BLUE") ||
                trace->unknown_type_counts.count("TYPE_DIST1") ||
                trace->unknown_type_counts.empty());
    // Sorted and grouped.
    EXPECT_TRUE(SortedByTime(trace->accelerometer));
    EXPECT_TRUE(SortedByTime(trace->waypoints));
    EXPECT_TRUE(SortedByTime(trace->wifi));
    for (const WifiScan& s : trace->wifi) {
      EXPECT_FALSE(s.entries.empty());
      for (const WifiEntry& e : s.entries) {
        EXPECT_EQ(e.bssid.size(), 17u) << e.bssid;
        EXPECT_LT(e.rssi_dbm, 0);
        EXPECT_GT(e.frequency_mhz, 2000);
        EXPECT_LE(e.last_seen_ms, s.t_ms + 1000);
      }
    }
    // Rotation vectors: unit quaternions with derived w.
    for (const TraceRotationVector& r : trace->rotation_vector) {
      EXPECT_FALSE(r.has_w);
      EXPECT_NEAR(r.w * r.w + r.x * r.x + r.y * r.y + r.z * r.z, 1.0, 1e-3);
    }
    EXPECT_EQ(TraceIdFromPath(path) + ".txt.gz",
              fs::path(path).filename().string());
  }
}

TEST(IlcTraceTest, SsidsWithSpacesAndEmptySsidsKeepTheirColumns) {
  Trace t;
  ASSERT_TRUE(
      ParseTraceLine(
          "100\tTYPE_WIFI\tJOY CITY\t04:40:a9:a1:a6:40\t-36\t5220\t95", &t)
          .ok());
  ASSERT_TRUE(
      ParseTraceLine("100\tTYPE_WIFI\t\t04:40:a9:a1:a6:41\t-37\t2412\t90", &t)
          .ok());
  ASSERT_TRUE(ParseTraceLine(
                  "200\tTYPE_WIFI\t  \t04:40:a9:a1:a6:42\t-80\t2437\t199", &t)
                  .ok());
  ASSERT_EQ(t.wifi.size(), 2u);
  ASSERT_EQ(t.wifi[0].entries.size(), 2u);
  EXPECT_EQ(t.wifi[0].entries[0].ssid, "JOY CITY");
  EXPECT_EQ(t.wifi[0].entries[0].bssid, "04:40:a9:a1:a6:40");
  EXPECT_EQ(t.wifi[0].entries[0].rssi_dbm, -36);
  EXPECT_EQ(t.wifi[0].entries[0].frequency_mhz, 5220);
  EXPECT_EQ(t.wifi[0].entries[0].last_seen_ms, 95);
  EXPECT_EQ(t.wifi[0].entries[1].ssid, "");
  EXPECT_EQ(t.wifi[0].entries[1].bssid, "04:40:a9:a1:a6:41");
  EXPECT_EQ(t.wifi[1].entries[0].ssid, "  ");
  EXPECT_EQ(t.wifi[1].t_ms, 200);
}

TEST(IlcTraceTest, NonAdjacentLinesOfOneScanAreGroupedByTheReader) {
  TraceReader reader;
  reader.Feed(
      "100\tTYPE_WIFI\ta\t00:00:00:00:00:01\t-50\t2412\t100\n"
      "110\tTYPE_ACCELEROMETER\t0\t0\t9.8\t3\n"
      "100\tTYPE_WIFI\tb\t00:00:00:00:00:02\t-60\t2412\t100\n");
  absl::StatusOr<Trace> t = reader.Finish();
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->wifi.size(), 1u);
  EXPECT_EQ(t->wifi[0].entries.size(), 2u);
}

TEST(IlcTraceTest, ChunkedFeedingEqualsWholeInput) {
  const std::string path = RealTraces(1, 1).at(0);
  gzFile gz = gzopen(path.c_str(), "rb");
  ASSERT_NE(gz, nullptr);
  std::string text;
  char buf[4096];
  int n;
  while ((n = gzread(gz, buf, sizeof(buf))) > 0) text.append(buf, n);
  gzclose(gz);
  TraceReader whole(ReadOptions(), "whole");
  whole.Feed(text);
  TraceReader pieces(ReadOptions(), "pieces");
  for (size_t i = 0; i < text.size(); i += 7)
    pieces.Feed(std::string_view(text).substr(i, 7));
  absl::StatusOr<Trace> a = whole.Finish(), b = pieces.Finish();
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(FormatTrace(*a), FormatTrace(*b));
  EXPECT_GT(a->accelerometer.size(), 100u);
}

// Found by the trace_reader fuzz target: a sensor-description line holding "SiteName:" set the
// site name and was also kept verbatim, so the written file read back to another header.
TEST(IlcTraceTest, HeaderLinesAreEitherParsedOrKeptNeverBoth) {
  TraceReader reader;
  reader.Feed(
      "#\tSiteID:s1\tSiteName:Mall\tFloorId:f1\tFloorName:F1\n"
      "#\ttype:1\tname:Accel\tSiteName:Elsewhere\n"
      "#\tSiteName:OnlyAName\tModel:m\n"
      "#\tModel:OnItsOwn\tAPILevel:27\n"
      "1000\tTYPE_WAYPOINT\t1\t2\n");
  absl::StatusOr<Trace> t = reader.Finish();
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->header.site_name, "Mall");
  EXPECT_EQ(t->header.model, "");
  EXPECT_EQ(t->header.extra_lines.size(), 3u);
  const std::string text = FormatTrace(*t);
  absl::StatusOr<Trace> t2 = ReadText(text);
  ASSERT_TRUE(t2.ok()) << t2.status();
  EXPECT_EQ(FormatTrace(*t2), text);
  EXPECT_EQ(t2->header.extra_lines, t->header.extra_lines);

  // A header with only a model (no brand) is still written and read back.
  Trace only_model;
  only_model.header.model = "Pixel";
  absl::StatusOr<Trace> t3 = ReadText(FormatTrace(only_model));
  ASSERT_TRUE(t3.ok()) << t3.status();
  EXPECT_EQ(t3->header.model, "Pixel");
}

TEST(IlcTraceTest, AKeptHeaderLineWithCarriageReturnsReadsBackTheSame) {
  // The reader takes one carriage return off every line; a kept header line keeps none, so
  // what is written reads back the same (a libFuzzer find: the reread lost two more each time).
  absl::StatusOr<Trace> t = ReadText("#\t4\r\r\r\n#\tSiteID:s1\r\n1000\tTYPE_WAYPOINT\t1\t2\r\n");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->header.extra_lines.size(), 1u);
  EXPECT_EQ(t->header.extra_lines[0], "4");
  const std::string text = FormatTrace(*t);
  absl::StatusOr<Trace> t2 = ReadText(text);
  ASSERT_TRUE(t2.ok()) << t2.status();
  EXPECT_EQ(FormatTrace(*t2), text);
}

TEST(IlcTraceTest, RoundTripThroughTextAndGzip) {
  const fs::path dir = TempDir();
  for (const std::string& path : RealTraces(1, 2)) {
    SCOPED_TRACE(path);
    absl::StatusOr<Trace> a = ReadTrace(path);
    ASSERT_TRUE(a.ok()) << a.status();
    for (const char* name : {"rt.txt", "rt.txt.gz"}) {
      const std::string out = (dir / name).string();
      ASSERT_TRUE(WriteTrace(*a, out).ok());
      absl::StatusOr<Trace> b = ReadTrace(out);
      ASSERT_TRUE(b.ok()) << b.status();
      EXPECT_EQ(FormatTrace(*a), FormatTrace(*b));
      ASSERT_EQ(a->accelerometer.size(), b->accelerometer.size());
      for (size_t i = 0; i < a->accelerometer.size(); ++i) {
        ASSERT_EQ(a->accelerometer[i].v, b->accelerometer[i].v);  // Exact.
        ASSERT_EQ(a->accelerometer[i].t_ms, b->accelerometer[i].t_ms);
      }
      ASSERT_EQ(a->wifi.size(), b->wifi.size());
      EXPECT_EQ(a->NumWifiEntries(), b->NumWifiEntries());
      EXPECT_EQ(a->header.site_id, b->header.site_id);
      EXPECT_EQ(a->header.extra_lines, b->header.extra_lines);
      EXPECT_EQ(a->waypoints.size(), b->waypoints.size());
    }
    // The gzip file really is gzip.
    const std::string bytes = ReadBytes((dir / "rt.txt.gz").string());
    ASSERT_GE(bytes.size(), 2u);
    EXPECT_EQ(static_cast<unsigned char>(bytes[0]), 0x1f);
    EXPECT_EQ(static_cast<unsigned char>(bytes[1]), 0x8b);
  }
  fs::remove_all(dir);
}

TEST(IlcTraceTest, ReadSplitTracesSelectsARoleAndRefusesNone) {
  const fs::path dir = TempDir();
  const std::string split = (dir / "split.tsv").string();
  {
    std::ofstream out(split);
    out << "site\tfloor\ttrace\trole\n"
        << "site2\tF1\ta\tsurvey\n"
        << "site2\tF2\tb\ttest\n"
        << "site2\tF2\tc\tsurvey\n"
        << "short\tline\n";
  }
  using Listed = std::map<std::string, std::string>;
  const std::string d = dir.string();
  absl::StatusOr<Listed> survey = ReadSplitTraces(split, "survey");
  ASSERT_TRUE(survey.ok()) << survey.status();
  EXPECT_EQ(*survey, (Listed{{"a", d + "/site2/F1/traces/a.txt.gz"},
                             {"c", d + "/site2/F2/traces/c.txt.gz"}}));
  absl::StatusOr<Listed> all = ReadSplitTraces(split, "");
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->size(), 3u);  // a, b and c; not the header's "trace"
  EXPECT_EQ(all->count("trace"), 0u);
  absl::StatusOr<Listed> typo = ReadSplitTraces(split, "tset");
  EXPECT_EQ(typo.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(typo.status().message().find("lists no trace of role 'tset'"), std::string::npos)
      << typo.status();
  absl::StatusOr<Listed> missing = ReadSplitTraces((dir / "nope.tsv").string(), "test");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("cannot read split"), std::string::npos);
  fs::remove_all(dir);
}

TEST(IlcTraceTest, TruncatedGzipIsReadUpToTheCut) {
  const fs::path dir = TempDir();
  const std::string path = RealTraces(1, 1).at(0);
  absl::StatusOr<Trace> full = ReadTrace(path);
  ASSERT_TRUE(full.ok());
  const std::string bytes = ReadBytes(path);
  for (double frac : {0.3, 0.6, 0.9}) {
    SCOPED_TRACE(frac);
    const std::string cut = (dir / "cut.txt.gz").string();
    WriteBytes(cut, bytes.substr(0, static_cast<size_t>(bytes.size() * frac)));
    absl::StatusOr<Trace> t = ReadTrace(cut);
    ASSERT_TRUE(t.ok()) << t.status();
    EXPECT_TRUE(t->truncated);
    EXPECT_FALSE(t->header.has_end_time);
    EXPECT_GT(t->accelerometer.size(), 0u);
    EXPECT_LT(t->accelerometer.size(), full->accelerometer.size());
    EXPECT_LE(t->skipped_lines, 1);
    // What was read is a prefix of the full trace, value for value.
    std::vector<TraceVector3> sorted_full = full->accelerometer;
    for (const TraceVector3& s : t->accelerometer) {
      const bool found = std::any_of(
          sorted_full.begin(), sorted_full.end(),
          [&](const auto& f) { return f.t_ms == s.t_ms && f.v == s.v; });
      ASSERT_TRUE(found) << s.t_ms;
    }
  }
  fs::remove_all(dir);
}

TEST(IlcTraceTest, TruncatedPlainTextSkipsTheCutLine) {
  const fs::path dir = TempDir();
  const std::string text =
      "#\tstartTime:1000\n"
      "1000\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3\n"
      "1020\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3\n"
      "1040\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.";  // Cut inside a number.
  WriteBytes((dir / "cut.txt").string(), text);
  absl::StatusOr<Trace> t = ReadTrace((dir / "cut.txt").string());
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->accelerometer.size(), 2u);
  EXPECT_EQ(t->skipped_lines, 1);
  EXPECT_TRUE(t->truncated_last_line);
  // A malformed last line is skipped even in a complete-looking file.
  WriteBytes((dir / "bad_last.txt").string(),
             "1000\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\n1020\tTYPE_"
             "ACCELEROMETER\t0.1\t0.");
  t = ReadTrace((dir / "bad_last.txt").string());
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->accelerometer.size(), 1u);
  EXPECT_EQ(t->skipped_lines, 1);
  fs::remove_all(dir);
}

TEST(IlcTraceTest, GarbageLinesAreErrorsWithLineNumbersInStrictMode) {
  const fs::path dir = TempDir();
  const std::string path = (dir / "garbage.txt").string();
  WriteBytes(path,
             "#\tstartTime:1000\n"
             "1000\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3\n"
             "\n"
             "1020\tTYPE_ACCELEROMETER\t0.1\tabc\t9.8\t3\n"
             "1040\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3\n"
             "this is not a trace line\n"
             "1060\tTYPE_FUTURE_SENSOR\t1\t2\n"
             "1080\tTYPE_WAYPOINT\t1.5\n"
             "1100\tTYPE_ACCELEROMETER\t0.1\t0.2\t9.8\t3\n"
             "#\tendTime:2000\n");
  absl::StatusOr<Trace> strict = ReadTrace(path);
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(strict.status().message()), HasSubstr(path + ":4:"));
  EXPECT_THAT(std::string(strict.status().message()), HasSubstr("'abc'"));

  ReadOptions lenient;
  lenient.strict = false;
  absl::StatusOr<Trace> t = ReadTrace(path, lenient);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->accelerometer.size(), 3u);
  EXPECT_EQ(t->skipped_lines, 3);  // abc, the prose line, the short waypoint.
  ASSERT_EQ(t->warnings.size(), 3u);
  EXPECT_THAT(t->warnings[0], HasSubstr(":4:"));
  EXPECT_THAT(t->warnings[1], HasSubstr(":6:"));
  EXPECT_THAT(t->warnings[2], HasSubstr(":8:"));
  EXPECT_EQ(t->unknown_type_counts.at("TYPE_FUTURE_SENSOR"), 1);
  EXPECT_TRUE(t->header.has_end_time);
  EXPECT_EQ(t->header.end_time_ms, 2000);
  fs::remove_all(dir);
}

TEST(IlcTraceTest, NanValuesAreKeptAndCounted) {
  Trace t;
  ASSERT_TRUE(
      ParseTraceLine("1000\tTYPE_ACCELEROMETER\tnan\t0.2\tNaN\t3", &t).ok());
  ASSERT_TRUE(ParseTraceLine("1020\tTYPE_GYROSCOPE\tinf\t-inf\t0\t3", &t).ok());
  ASSERT_EQ(t.accelerometer.size(), 1u);
  EXPECT_TRUE(std::isnan(t.accelerometer[0].v.x()));
  EXPECT_DOUBLE_EQ(t.accelerometer[0].v.y(), 0.2);
  EXPECT_TRUE(std::isinf(t.gyroscope[0].v.x()));
  EXPECT_EQ(t.non_finite_values, 4);
  // And they survive a write/read cycle.
  TraceReader r;
  r.Feed(FormatTrace(t));
  absl::StatusOr<Trace> back = r.Finish();
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(std::isnan(back->accelerometer[0].v.z()));
  EXPECT_EQ(back->non_finite_values, 4);
}

TEST(IlcTraceTest, RotationVectorWithAndWithoutW) {
  Trace t;
  ASSERT_TRUE(
      ParseTraceLine("1\tTYPE_ROTATION_VECTOR\t0.1\t0.2\t0.3\t3", &t).ok());
  ASSERT_TRUE(
      ParseTraceLine("2\tTYPE_ROTATION_VECTOR\t0.1\t0.2\t0.3\t-0.927\t2", &t)
          .ok());
  ASSERT_TRUE(
      ParseTraceLine("3\tTYPE_ROTATION_VECTOR\t0.1\t0.2\t0.3", &t).ok());
  ASSERT_EQ(t.rotation_vector.size(), 3u);
  EXPECT_FALSE(t.rotation_vector[0].has_w);
  EXPECT_NEAR(t.rotation_vector[0].w, std::sqrt(1 - 0.14), 1e-12);
  EXPECT_EQ(t.rotation_vector[0].accuracy, 3);
  EXPECT_TRUE(t.rotation_vector[1].has_w);
  EXPECT_DOUBLE_EQ(t.rotation_vector[1].w, -0.927);
  EXPECT_EQ(t.rotation_vector[1].accuracy, 2);
  EXPECT_EQ(t.rotation_vector[2].accuracy, kNoAccuracy);
}

TEST(IlcTraceTest, EmptyAndMissingFiles) {
  const fs::path dir = TempDir();
  const std::string empty = (dir / "empty.txt").string();
  WriteBytes(empty, "");
  absl::StatusOr<Trace> t = ReadTrace(empty);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_TRUE(t->accelerometer.empty());
  EXPECT_TRUE(t->wifi.empty());
  EXPECT_EQ(t->TimeRangeMs(), std::make_pair(int64_t{0}, int64_t{0}));

  const std::string missing = (dir / "no_such_trace.txt.gz").string();
  absl::StatusOr<Trace> m = ReadTrace(missing);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(m.status().message()), HasSubstr(missing));
  fs::remove_all(dir);
}

TEST(IlcTraceTest, CorruptGzipDoesNotCrash) {
  const fs::path dir = TempDir();
  std::string bytes = ReadBytes(RealTraces(1, 1).at(0));
  for (size_t i = bytes.size() / 2; i < bytes.size() / 2 + 64; ++i)
    bytes[i] ^= 0x5a;
  const std::string path = (dir / "corrupt.txt.gz").string();
  WriteBytes(path, bytes);
  ReadOptions lenient;
  lenient.strict = false;
  absl::StatusOr<Trace> t = ReadTrace(path, lenient);
  // Either a clean error or a partial trace; never a crash.
  if (t.ok()) {
    EXPECT_TRUE(t->truncated || t->skipped_lines > 0);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace xins::client
