#include "xins/server/recorder.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include <google/protobuf/io/gzip_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl.h>
#include <google/protobuf/util/delimited_message_util.h>

#include "absl/strings/str_cat.h"
#include "xins/server/log.h"
#include "xins/server/session_registry.h"

namespace xins::server {

struct SessionRecorder::Impl {
  explicit Impl(int fd) : file(fd), gzip(&file) { file.SetCloseOnDelete(true); }
  google::protobuf::io::FileOutputStream file;
  google::protobuf::io::GzipOutputStream gzip;
  bool failed = false;
};

SessionRecorder::SessionRecorder(std::string path, std::unique_ptr<Impl> impl)
    : path_(std::move(path)), impl_(std::move(impl)) {}

SessionRecorder::~SessionRecorder() {
  if (!impl_->failed && !impl_->gzip.Close()) {
    Log(LogLevel::kWarning, "recording: close failed", {{"file", path_}});
  }
}

absl::StatusOr<std::unique_ptr<SessionRecorder>> SessionRecorder::Create(
    const std::string& dir, const v1::TrackStart& start) {
  const int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
  std::string path = absl::StrCat(dir, "/", now_ms, "-", RandomHexId().substr(0, 16), ".xrec.gz");
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) {
    return absl::InternalError(
        absl::StrCat("cannot create recording '", path, "': ", std::strerror(errno)));
  }
  std::unique_ptr<SessionRecorder> r(new SessionRecorder(path, std::make_unique<Impl>(fd)));
  v1::TrackRequest request;
  *request.mutable_start() = start;
  request.mutable_start()->clear_resume_session_id();
  request.mutable_start()->clear_resume_token();
  if (!r->Append(request) || !r->impl_->gzip.Flush()) {
    return absl::InternalError(absl::StrCat("cannot write recording '", path, "'"));
  }
  return r;
}

bool SessionRecorder::Append(const v1::TrackRequest& request) {
  if (impl_->failed) return false;
  if (!google::protobuf::util::SerializeDelimitedToZeroCopyStream(request, &impl_->gzip)) {
    impl_->failed = true;
    Log(LogLevel::kWarning, "recording: write failed; this session is no longer recorded",
        {{"file", path_}, {"error", std::strerror(impl_->file.GetErrno())}});
    return false;
  }
  return true;
}

void SessionRecorder::Write(const v1::SensorBatch& batch) {
  v1::TrackRequest request;
  *request.mutable_batch() = batch;
  if (!Append(request)) return;
  if (++since_flush_ >= kFlushEvery) {
    since_flush_ = 0;
    impl_->gzip.Flush();
  }
}

}  // namespace xins::server
