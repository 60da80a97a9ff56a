#include "xins/client/recording.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <google/protobuf/io/gzip_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl.h>
#include <google/protobuf/util/delimited_message_util.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace xins::client {

bool IsRecordingPath(const std::string& path) { return absl::EndsWith(path, ".xrec.gz"); }

absl::StatusOr<Recording> ReadRecording(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const std::string why = std::strerror(errno);
    if (errno == ENOENT) return absl::NotFoundError(absl::StrCat(path, ": ", why));
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", why));
  }
  google::protobuf::io::FileInputStream file(fd);
  file.SetCloseOnDelete(true);
  google::protobuf::io::GzipInputStream gzip(&file, google::protobuf::io::GzipInputStream::GZIP);
  Recording out;
  for (size_t n = 0;; ++n) {
    v1::TrackRequest request;
    bool clean_eof = false;
    if (!google::protobuf::util::ParseDelimitedFromZeroCopyStream(&request, &gzip, &clean_eof)) {
      if (clean_eof && gzip.ZlibErrorMessage() == nullptr && n > 0) break;
      const char* zlib = gzip.ZlibErrorMessage();
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": not a complete xinsd recording: message ", n + 1, " ",
          n == 0 && clean_eof ? "missing (empty file)"
                              : "is cut short or corrupt (was xinsd killed before it closed "
                                "the file?)",
          zlib ? absl::StrCat(" [zlib: ", zlib, "]") : ""));
    }
    if (n == 0) {
      if (!request.has_start()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": a recording must begin with a TrackRequest.start"));
      }
      out.start = request.start();
    } else if (request.has_batch()) {
      out.batches.push_back(std::move(*request.mutable_batch()));
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": message ", n + 1, " is not a TrackRequest.batch"));
    }
  }
  return out;
}

}  // namespace xins::client
