// SessionRecorder (xinsd --record-dir): what it writes reads back, in order, with protobuf's
// own gzip and delimited readers (the format documented in recorder.h).
#include "xins/server/recorder.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include <google/protobuf/io/gzip_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl.h>
#include <google/protobuf/util/delimited_message_util.h>

namespace xins::server {
namespace {

std::vector<v1::TrackRequest> ReadAll(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  EXPECT_GE(fd, 0);
  google::protobuf::io::FileInputStream file(fd);
  file.SetCloseOnDelete(true);
  google::protobuf::io::GzipInputStream gzip(&file);
  std::vector<v1::TrackRequest> out;
  for (;;) {
    v1::TrackRequest r;
    bool clean_eof = false;
    if (!google::protobuf::util::ParseDelimitedFromZeroCopyStream(&r, &gzip, &clean_eof)) break;
    out.push_back(std::move(r));
  }
  return out;
}

TEST(SessionRecorder, WritesTheStartWithoutResumeFieldsThenEveryBatchInOrder) {
  char tmpl[] = "/tmp/recorder_test_XXXXXX";
  const std::string dir = ::mkdtemp(tmpl);
  v1::TrackStart start;
  start.set_venue_id("mall");
  start.set_device_id("phone-1");
  start.set_resume_session_id("secret-id");
  start.set_resume_token("secret-token");
  std::string path;
  {
    auto recorder = SessionRecorder::Create(dir, start);
    ASSERT_TRUE(recorder.ok()) << recorder.status();
    path = (*recorder)->path();
    for (int i = 1; i <= 60; ++i) {
      v1::SensorBatch b;
      b.set_seq(i);
      auto* a = b.add_accelerometer();
      a->set_t_us(i * 200000);
      a->set_z(9.81f);
      (*recorder)->Write(b);
    }
  }
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u) << "recordings hold location data: owner-only";
  EXPECT_EQ(path.find("secret"), std::string::npos);
  EXPECT_NE(path.find(".xrec.gz"), std::string::npos);

  const auto requests = ReadAll(path);
  ASSERT_EQ(requests.size(), 61u);
  ASSERT_TRUE(requests[0].has_start());
  EXPECT_EQ(requests[0].start().venue_id(), "mall");
  EXPECT_TRUE(requests[0].start().resume_session_id().empty());
  EXPECT_TRUE(requests[0].start().resume_token().empty());
  for (int i = 1; i <= 60; ++i) {
    ASSERT_TRUE(requests[i].has_batch());
    EXPECT_EQ(requests[i].batch().seq(), static_cast<uint64_t>(i));
  }
  std::filesystem::remove_all(dir);
}

TEST(SessionRecorder, AMissingDirectoryIsAClearError) {
  v1::TrackStart start;
  auto recorder = SessionRecorder::Create("/nonexistent-dir-for-xins", start);
  ASSERT_FALSE(recorder.ok());
  EXPECT_NE(recorder.status().message().find("/nonexistent-dir-for-xins"), std::string::npos);
}

}  // namespace
}  // namespace xins::server
