#include "xins/server/admin_service.h"

#include <boost/asio/post.hpp>

#include "xins/server/status.h"

namespace xins::server {

template <typename Req, typename Resp>
grpc::ServerUnaryReactor* AdminService::Run(grpc::CallbackServerContext* ctx, const char* method,
                                            const Req* req, Resp* resp,
                                            absl::StatusOr<Resp> (AdminCore::*fn)(const Req&)) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  std::string_view authorization;
  const auto& md = ctx->client_metadata();
  if (auto it = md.find("authorization"); it != md.end()) {
    authorization = std::string_view(it->second.data(), it->second.size());
  }
  if (absl::Status auth = auth_->Check(authorization); !auth.ok()) {
    metrics_->Add(metric::kAuthFailures, {{"method", method}});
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

}  // namespace xins::server
