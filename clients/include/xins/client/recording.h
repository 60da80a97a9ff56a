// Reads the session recordings of xinsd --record-dir (server/include/xins/server/recorder.h):
// a gzip stream of length-delimited xins.v1.TrackRequest, the start first, then the batches.
// xins-replay replays them like ILC traces, so recorded traffic becomes a load test.
#ifndef XINS_CLIENT_RECORDING_H_
#define XINS_CLIENT_RECORDING_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "xins/v1/locator.pb.h"

namespace xins::client {

struct Recording {
  v1::TrackStart start;
  std::vector<v1::SensorBatch> batches;
};

// True for the file names xinsd writes (*.xrec.gz).
bool IsRecordingPath(const std::string& path);

// NOT_FOUND for a missing file; INVALID_ARGUMENT, naming the file and the message number, for
// a file that is not gzip, is cut short (e.g. xinsd was killed before it closed the file),
// holds a message that does not parse, or does not begin with a start.
absl::StatusOr<Recording> ReadRecording(const std::string& path);

}  // namespace xins::client

#endif  // XINS_CLIENT_RECORDING_H_
