// xinsd --record-dir DIR: each session's requests saved to a file, so that a day's real traffic
// can be replayed as a load test (xins-replay takes these files as well as ILC traces).
//
// The files hold personal location data (every sensor sample and WiFi scan of a phone's walk):
// the option is off by default, the files are created mode 0600, and operators must treat the
// directory like any other store of location history.
//
// Format: DIR/<unix_ms>-<16 random hex>.xrec.gz (not the session id, which a file name would
// leak to anyone listing the directory), a gzip stream of
// length-delimited xins.v1.TrackRequest messages (varint size, then the message: protobuf's
// delimited format, google/protobuf/util/delimited_message_util.h): the start first (with the
// resume fields cleared), then every batch in the order the session consumed it. The stream is
// flushed every kFlushEvery batches and closed when the session ends; a file cut short by a
// crash is readable up to its last flush.
#ifndef XINS_SERVER_RECORDER_H_
#define XINS_SERVER_RECORDER_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "xins/v1/locator.pb.h"

namespace xins::server {

class SessionRecorder {
 public:
  static constexpr int kFlushEvery = 25;  // ~5 s of 200 ms batches

  // Creates the file for a new session and writes its start.
  static absl::StatusOr<std::unique_ptr<SessionRecorder>> Create(const std::string& dir,
                                                                 const v1::TrackStart& start);
  ~SessionRecorder();

  // Appends one batch. Write errors are logged once and recording of this session stops.
  void Write(const v1::SensorBatch& batch);
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  SessionRecorder(std::string path, std::unique_ptr<Impl> impl);
  bool Append(const v1::TrackRequest& request);

  std::string path_;
  std::unique_ptr<Impl> impl_;
  int since_flush_ = 0;
};

}  // namespace xins::server

#endif  // XINS_SERVER_RECORDER_H_
