// xins.v1.MapAdmin over gRPC: a thin adapter. It checks the bearer token, then runs the call's
// AdminCore method on the worker pool (SQLite may block) and finishes the reactor from there.
// UploadSurvey is a client stream: the header, then chunks, collected (bounded by
// kMaxSurveyFingerprints) and added all or nothing when the client closes its side.
#ifndef XINS_SERVER_ADMIN_SERVICE_H_
#define XINS_SERVER_ADMIN_SERVICE_H_

#include <boost/asio/thread_pool.hpp>

#include "xins/server/admin_core.h"
#include "xins/mapstore/store.h"
#include "xins/server/auth.h"
#include "xins/server/metrics.h"
#include "xins/v1/admin.grpc.pb.h"

namespace xins::server {

class AdminService final : public v1::MapAdmin::CallbackService {
 public:
  AdminService(AdminCore* core, const AdminAuth* auth, MetricsRegistry* metrics,
               boost::asio::thread_pool* pool)
      : core_(core), auth_(auth), metrics_(metrics), pool_(pool) {}

  grpc::ServerUnaryReactor* CreateVenue(grpc::CallbackServerContext* ctx,
                                        const v1::CreateVenueRequest* req,
                                        v1::Venue* resp) override;
  grpc::ServerUnaryReactor* GetVenue(grpc::CallbackServerContext* ctx,
                                     const v1::GetVenueRequest* req, v1::Venue* resp) override;
  grpc::ServerUnaryReactor* ListVenues(grpc::CallbackServerContext* ctx,
                                       const v1::ListVenuesRequest* req,
                                       v1::ListVenuesResponse* resp) override;
  grpc::ServerUnaryReactor* UpdateVenue(grpc::CallbackServerContext* ctx,
                                        const v1::UpdateVenueRequest* req,
                                        v1::Venue* resp) override;
  grpc::ServerUnaryReactor* DeleteVenue(grpc::CallbackServerContext* ctx,
                                        const v1::DeleteVenueRequest* req,
                                        v1::DeleteVenueResponse* resp) override;
  grpc::ServerUnaryReactor* Publish(grpc::CallbackServerContext* ctx,
                                    const v1::PublishRequest* req,
                                    v1::MapVersion* resp) override;
  grpc::ServerUnaryReactor* ListVersions(grpc::CallbackServerContext* ctx,
                                         const v1::ListVersionsRequest* req,
                                         v1::ListVersionsResponse* resp) override;

#define XINS_ADMIN_UNARY(Method, Req, Resp)                                              \
  grpc::ServerUnaryReactor* Method(grpc::CallbackServerContext* ctx, const v1::Req* req, \
                                   v1::Resp* resp) override {                            \
    return Run(ctx, #Method, req, resp, &AdminCore::Method);                             \
  }
  XINS_ADMIN_UNARY(PutFloor, PutFloorRequest, Floor)
  XINS_ADMIN_UNARY(GetFloor, GetFloorRequest, Floor)
  XINS_ADMIN_UNARY(ListFloors, ListFloorsRequest, ListFloorsResponse)
  XINS_ADMIN_UNARY(DeleteFloor, DeleteFloorRequest, DeleteFloorResponse)
  XINS_ADMIN_UNARY(PutLandmark, PutLandmarkRequest, Landmark)
  XINS_ADMIN_UNARY(ListLandmarks, ListLandmarksRequest, ListLandmarksResponse)
  XINS_ADMIN_UNARY(DeleteLandmark, DeleteLandmarkRequest, DeleteLandmarkResponse)
  XINS_ADMIN_UNARY(DeleteSurvey, DeleteSurveyRequest, DeleteSurveyResponse)
  XINS_ADMIN_UNARY(CreateApiKey, CreateApiKeyRequest, CreateApiKeyResponse)
  XINS_ADMIN_UNARY(ListApiKeys, ListApiKeysRequest, ListApiKeysResponse)
  XINS_ADMIN_UNARY(RevokeApiKey, RevokeApiKeyRequest, ApiKey)
  XINS_ADMIN_UNARY(ExportApiKeys, ExportApiKeysRequest, ExportApiKeysResponse)
#undef XINS_ADMIN_UNARY

  // ExportVersion's chunks: at most this much data each, within every client's 4 MiB default.
  static constexpr size_t kExportChunkBytes = size_t{1} << 20;
  grpc::ServerWriteReactor<v1::ExportVersionChunk>* ExportVersion(
      grpc::CallbackServerContext* ctx, const v1::ExportVersionRequest* req) override;

  // One upload is one store call, so it takes what one call may add.
  static constexpr size_t kMaxSurveyFingerprints = mapstore::kMaxFingerprintsPerCall;
  grpc::ServerReadReactor<v1::UploadSurveyRequest>* UploadSurvey(
      grpc::CallbackServerContext* ctx, v1::UploadSurveyResponse* resp) override;

 private:
  friend class UploadSurveyReactor;
  friend class ExportVersionReactor;
  // OK, or UNAUTHENTICATED (counted in xins_auth_failures_total{method}).
  absl::Status Authenticate(grpc::CallbackServerContext* ctx, const char* method);

  template <typename Req, typename Resp>
  grpc::ServerUnaryReactor* Run(grpc::CallbackServerContext* ctx, const char* method,
                                const Req* req, Resp* resp,
                                absl::StatusOr<Resp> (AdminCore::*fn)(const Req&));

  AdminCore* core_;
  const AdminAuth* auth_;
  MetricsRegistry* metrics_;
  boost::asio::thread_pool* pool_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_ADMIN_SERVICE_H_
