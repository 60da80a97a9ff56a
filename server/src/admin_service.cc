#include "xins/server/admin_service.h"

#include <boost/asio/post.hpp>

#include "absl/strings/str_cat.h"
#include "xins/server/peer_limits.h"  // Sha256Hex
#include "xins/server/status.h"

namespace xins::server {

absl::Status AdminService::Authenticate(grpc::CallbackServerContext* ctx, const char* method) {
  std::string_view authorization;
  const auto& md = ctx->client_metadata();
  if (auto it = md.find("authorization"); it != md.end()) {
    authorization = std::string_view(it->second.data(), it->second.size());
  }
  absl::Status auth = auth_->Check(authorization);
  if (!auth.ok()) metrics_->Add(metric::kAuthFailures, {{"method", method}});
  return auth;
}

template <typename Req, typename Resp>
grpc::ServerUnaryReactor* AdminService::Run(grpc::CallbackServerContext* ctx, const char* method,
                                            const Req* req, Resp* resp,
                                            absl::StatusOr<Resp> (AdminCore::*fn)(const Req&)) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  if (absl::Status auth = Authenticate(ctx, method); !auth.ok()) {
    reactor->Finish(ToGrpcStatus(auth));
    return reactor;
  }
  boost::asio::post(*pool_, [this, reactor, req, resp, fn] {
    absl::StatusOr<Resp> result = (core_->*fn)(*req);
    if (result.ok()) *resp = *std::move(result);
    reactor->Finish(ToGrpcStatus(result.status()));
  });
  return reactor;
}

grpc::ServerUnaryReactor* AdminService::CreateVenue(grpc::CallbackServerContext* ctx,
                                                    const v1::CreateVenueRequest* req,
                                                    v1::Venue* resp) {
  return Run(ctx, "CreateVenue", req, resp, &AdminCore::CreateVenue);
}
grpc::ServerUnaryReactor* AdminService::GetVenue(grpc::CallbackServerContext* ctx,
                                                 const v1::GetVenueRequest* req,
                                                 v1::Venue* resp) {
  return Run(ctx, "GetVenue", req, resp, &AdminCore::GetVenue);
}
grpc::ServerUnaryReactor* AdminService::ListVenues(grpc::CallbackServerContext* ctx,
                                                   const v1::ListVenuesRequest* req,
                                                   v1::ListVenuesResponse* resp) {
  return Run(ctx, "ListVenues", req, resp, &AdminCore::ListVenues);
}
grpc::ServerUnaryReactor* AdminService::UpdateVenue(grpc::CallbackServerContext* ctx,
                                                    const v1::UpdateVenueRequest* req,
                                                    v1::Venue* resp) {
  return Run(ctx, "UpdateVenue", req, resp, &AdminCore::UpdateVenue);
}
grpc::ServerUnaryReactor* AdminService::DeleteVenue(grpc::CallbackServerContext* ctx,
                                                    const v1::DeleteVenueRequest* req,
                                                    v1::DeleteVenueResponse* resp) {
  return Run(ctx, "DeleteVenue", req, resp, &AdminCore::DeleteVenue);
}
grpc::ServerUnaryReactor* AdminService::Publish(grpc::CallbackServerContext* ctx,
                                                const v1::PublishRequest* req,
                                                v1::MapVersion* resp) {
  return Run(ctx, "Publish", req, resp, &AdminCore::Publish);
}
grpc::ServerUnaryReactor* AdminService::ListVersions(grpc::CallbackServerContext* ctx,
                                                     const v1::ListVersionsRequest* req,
                                                     v1::ListVersionsResponse* resp) {
  return Run(ctx, "ListVersions", req, resp, &AdminCore::ListVersions);
}

class UploadSurveyReactor final : public grpc::ServerReadReactor<v1::UploadSurveyRequest> {
 public:
  UploadSurveyReactor(AdminService* service, grpc::CallbackServerContext* ctx,
                      v1::UploadSurveyResponse* resp)
      : service_(service), resp_(resp) {
    if (absl::Status auth = service_->Authenticate(ctx, "UploadSurvey"); !auth.ok()) {
      Finish(ToGrpcStatus(auth));
      return;
    }
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      // The client closed its side: add everything, all or nothing, on the worker pool.
      if (!have_header_) {
        Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                            "UploadSurvey needs a header message first"));
        return;
      }
      boost::asio::post(*service_->pool_, [this] {
        auto result = service_->core_->UploadSurvey(header_, fingerprints_);
        if (result.ok()) *resp_ = *result;
        Finish(ToGrpcStatus(result.status()));
      });
      return;
    }
    if (!have_header_) {
      if (!request_.has_header()) {
        Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                            "the first UploadSurveyRequest must be the header"));
        return;
      }
      header_ = request_.header();
      have_header_ = true;
    } else if (request_.has_chunk()) {
      const auto& fps = request_.chunk().fingerprints();
      if (fingerprints_.size() + fps.size() > AdminService::kMaxSurveyFingerprints) {
        Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                            absl::StrCat("more than ", AdminService::kMaxSurveyFingerprints,
                                         " fingerprints in one UploadSurvey stream; split the "
                                         "upload into several streams (nothing was added)")));
        return;
      }
      fingerprints_.insert(fingerprints_.end(), fps.begin(), fps.end());
    } else {
      Finish(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                          "after the header, UploadSurveyRequest must carry a chunk"));
      return;
    }
    StartRead(&request_);
  }

  void OnDone() override { delete this; }

 private:
  AdminService* service_;
  v1::UploadSurveyResponse* resp_;
  v1::UploadSurveyRequest request_;
  bool have_header_ = false;
  v1::SurveyHeader header_;
  std::vector<v1::Fingerprint> fingerprints_;
};

grpc::ServerReadReactor<v1::UploadSurveyRequest>* AdminService::UploadSurvey(
    grpc::CallbackServerContext* ctx, v1::UploadSurveyResponse* resp) {
  return new UploadSurveyReactor(this, ctx, resp);
}

// Encodes the version on the worker pool, then writes it a chunk at a time.
class ExportVersionReactor final : public grpc::ServerWriteReactor<v1::ExportVersionChunk> {
 public:
  ExportVersionReactor(AdminService* service, grpc::CallbackServerContext* ctx,
                       const v1::ExportVersionRequest* req) {
    if (absl::Status auth = service->Authenticate(ctx, "ExportVersion"); !auth.ok()) {
      Finish(ToGrpcStatus(auth));
      return;
    }
    boost::asio::post(*service->pool_, [this, service, req] {
      absl::StatusOr<std::string> encoded = service->core_->ExportVersion(*req);
      if (!encoded.ok()) {
        Finish(ToGrpcStatus(encoded.status()));
        return;
      }
      encoded_ = *std::move(encoded);
      sha256_ = Sha256Hex(encoded_);
      WriteNext();
    });
  }

  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the reader went away"));
      return;
    }
    if (sent_ >= encoded_.size()) {
      Finish(grpc::Status::OK);
      return;
    }
    WriteNext();
  }

  void OnDone() override { delete this; }

 private:
  void WriteNext() {
    chunk_.Clear();
    if (sent_ == 0) chunk_.set_total_bytes(static_cast<int64_t>(encoded_.size()));
    const size_t n = std::min(AdminService::kExportChunkBytes, encoded_.size() - sent_);
    chunk_.set_data(encoded_.substr(sent_, n));
    sent_ += n;
    if (sent_ == encoded_.size()) chunk_.set_sha256(sha256_);
    StartWrite(&chunk_);
  }

  std::string encoded_;
  std::string sha256_;
  size_t sent_ = 0;
  v1::ExportVersionChunk chunk_;
};

grpc::ServerWriteReactor<v1::ExportVersionChunk>* AdminService::ExportVersion(
    grpc::CallbackServerContext* ctx, const v1::ExportVersionRequest* req) {
  return new ExportVersionReactor(this, ctx, req);
}

}  // namespace xins::server
