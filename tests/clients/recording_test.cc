// The recording format round trip: xinsd's SessionRecorder writes, xins_client's ReadRecording
// reads; cut-short and foreign files are clear errors.
#include "xins/client/recording.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "xins/server/recorder.h"

namespace xins::client {
namespace {

class RecordingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/recording_test_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // A recording of `n` batches; returns its path.
  std::string Record(int n) {
    v1::TrackStart start;
    start.set_venue_id("mall");
    start.set_device_id("phone");
    auto recorder = server::SessionRecorder::Create(dir_, start);
    EXPECT_TRUE(recorder.ok()) << recorder.status();
    for (int i = 1; i <= n; ++i) {
      v1::SensorBatch b;
      b.set_seq(i);
      for (int k = 0; k < 10; ++k) {
        auto* a = b.add_accelerometer();
        a->set_t_us(i * 200000 + k * 20000);
        a->set_x(0.01f * k);
        a->set_z(9.81f);
      }
      (*recorder)->Write(b);
    }
    return (*recorder)->path();  // closed when the recorder goes
  }

  std::string dir_;
};

TEST_F(RecordingTest, WhatXinsdRecordsReadsBackInOrder) {
  const std::string path = Record(40);
  EXPECT_TRUE(IsRecordingPath(path));
  auto rec = ReadRecording(path);
  ASSERT_TRUE(rec.ok()) << rec.status();
  EXPECT_EQ(rec->start.venue_id(), "mall");
  ASSERT_EQ(rec->batches.size(), 40u);
  for (int i = 0; i < 40; ++i) EXPECT_EQ(rec->batches[i].seq(), static_cast<uint64_t>(i + 1));
  EXPECT_EQ(rec->batches[39].accelerometer_size(), 10);
}

TEST_F(RecordingTest, ACutShortFileIsAnError) {
  const std::string path = Record(40);
  const auto size = std::filesystem::file_size(path);
  for (double keep : {0.3, 0.6, 0.95}) {
    const std::string cut = dir_ + "/cut.xrec.gz";
    std::filesystem::copy_file(path, cut, std::filesystem::copy_options::overwrite_existing);
    std::filesystem::resize_file(cut, static_cast<uintmax_t>(size * keep));
    auto rec = ReadRecording(cut);
    ASSERT_FALSE(rec.ok()) << "kept " << keep;
    EXPECT_EQ(rec.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(rec.status().message().find("cut short"), std::string::npos) << rec.status();
  }
}

TEST_F(RecordingTest, ForeignAndMissingFilesAreErrors) {
  EXPECT_EQ(ReadRecording(dir_ + "/none.xrec.gz").status().code(), absl::StatusCode::kNotFound);
  const std::string text = dir_ + "/text.xrec.gz";
  std::ofstream(text) << "TYPE_ACCELEROMETER 1 2 3\n";
  EXPECT_EQ(ReadRecording(text).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string empty = dir_ + "/empty.xrec.gz";
  std::ofstream(empty).close();
  EXPECT_EQ(ReadRecording(empty).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace xins::client
