// MapAdmin's logic, shared by the gRPC service and the HTTP JSON mirror: protobuf request in,
// protobuf response or absl::Status out. Authentication happens in the adapters, before this.
// Calls may block on SQLite; adapters run them on the worker pool, never on gRPC threads.
#ifndef XINS_SERVER_ADMIN_CORE_H_
#define XINS_SERVER_ADMIN_CORE_H_

#include "absl/status/statusor.h"
#include "xins/mapstore/store.h"
#include "xins/server/session_registry.h"
#include "xins/v1/admin.pb.h"

namespace xins::server {

class AdminCore {
 public:
  AdminCore(mapstore::Store* store, SessionRegistry* sessions)
      : store_(store), sessions_(sessions) {}

  absl::StatusOr<v1::Venue> CreateVenue(const v1::CreateVenueRequest& req);
  absl::StatusOr<v1::Venue> GetVenue(const v1::GetVenueRequest& req);
  absl::StatusOr<v1::ListVenuesResponse> ListVenues(const v1::ListVenuesRequest& req);
  absl::StatusOr<v1::Venue> UpdateVenue(const v1::UpdateVenueRequest& req);
  absl::StatusOr<v1::DeleteVenueResponse> DeleteVenue(const v1::DeleteVenueRequest& req);
  absl::StatusOr<v1::MapVersion> Publish(const v1::PublishRequest& req);
  absl::StatusOr<v1::ListVersionsResponse> ListVersions(const v1::ListVersionsRequest& req);

 private:
  v1::Venue ToProto(const mapstore::Venue& v) const;

  mapstore::Store* store_;
  SessionRegistry* sessions_;
};

}  // namespace xins::server

#endif  // XINS_SERVER_ADMIN_CORE_H_
