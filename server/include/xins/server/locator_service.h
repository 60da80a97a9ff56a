// xins.v1.Locator over gRPC (callback API).
//
// Track: one ServerBidiReactor per stream. The first message must be a start; it is checked
// on the worker pool (the store lookup may block), the session is registered, pinned to the
// venue's published map version (its immutable engine::Venue snapshot), and TrackStarted is
// written. Each batch is validated and converted on the gRPC thread (cheap), then processed
// by the session's engine::SessionEngine in the session's queue (session_queue.h), so gRPC
// threads never run filter work and a session's batches run in order, one at a time.
//
// Back-pressure: at most kMaxPendingBatches batches wait for the engine and at most
// kMaxQueuedWrites responses wait for the client; beyond either, the reactor stops reading,
// so gRPC flow control slows the client down. Memory per stream stays bounded.
// Session creation and batch processing are LocatorCore's (locator_core.h), shared with the HTTP
// JSON session API. Locate, Route and FindPlaces: LocatorCore's on the worker pool.
//
// Quotas (peer_limits.h): the caller is the call's app key (x-api-key metadata), or its peer
// address (or the last hop of its x-forwarded-for metadata from a --trusted-proxy); a bad key
// ends the call UNAUTHENTICATED, and a key works for its own venue only (PERMISSION_DENIED). A new session takes one of its session
// starts and counts against its live sessions; every message read takes its bytes; a Locate
// takes a request and its bytes. Past a quota the call ends with RESOURCE_EXHAUSTED and
// grpc-retry-pushback-ms trailing metadata; a stream's session stays resumable.
//
// Lifecycle (session_registry.h): the first message must be a start (or a resume: start with
// resume_session_id and resume_token) within start_timeout, else DEADLINE_EXCEEDED. A client
// that half-closes ends its session once its batches are answered. A stream that breaks
// (cancelled, connection lost, an error status) leaves the session detached: a new stream
// resumes it by id and token within --session-idle-timeout-s, with the same engine state, and
// TrackStarted.resumed set. Terminations (shutdown, forced venue delete, idle, max duration)
// drain: the reactor stops reading, answers every batch already read, then ends the stream
// with the terminating status.
#ifndef XINS_SERVER_LOCATOR_SERVICE_H_
#define XINS_SERVER_LOCATOR_SERVICE_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>

#include "xins/server/locator_core.h"
#include "xins/server/metrics.h"
#include "xins/server/peer_limits.h"
#include "xins/server/session_registry.h"
#include "xins/v1/locator.grpc.pb.h"

namespace xins::server {

class LocatorService final : public v1::Locator::CallbackService {
 public:
  static constexpr int kMaxPendingBatches = 8;
  static constexpr size_t kMaxQueuedWrites = 64;

  LocatorService(LocatorCore* core, SessionRegistry* sessions, PeerLimits* limits,
                 MetricsRegistry* metrics,
                 std::chrono::steady_clock::duration start_timeout = std::chrono::seconds(10))
      : core_(core),
        sessions_(sessions),
        limits_(limits),
        metrics_(metrics),
        start_timeout_(start_timeout) {}

  grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse>* Track(
      grpc::CallbackServerContext* ctx) override;
  grpc::ServerUnaryReactor* Locate(grpc::CallbackServerContext* ctx,
                                   const v1::LocateRequest* req,
                                   v1::LocateResponse* resp) override;
  grpc::ServerUnaryReactor* Route(grpc::CallbackServerContext* ctx, const v1::RouteRequest* req,
                                  v1::RouteResponse* resp) override;
  grpc::ServerUnaryReactor* FindPlaces(grpc::CallbackServerContext* ctx,
                                       const v1::FindPlacesRequest* req,
                                       v1::FindPlacesResponse* resp) override;

  // From now on new Track streams are refused with UNAVAILABLE.
  void BeginShutdown() { shutting_down_ = true; }

 private:
  friend class TrackReactor;
  // Who calls (PeerLimits::Identify of the call's peer, x-forwarded-for and x-api-key).
  absl::StatusOr<Caller> CallerOf(const grpc::CallbackServerContext& ctx) const;
  template <typename Response>
  grpc::ServerUnaryReactor* Unary(grpc::CallbackServerContext* ctx, const std::string& venue_id,
                                  size_t request_bytes, Response* resp,
                                  std::function<absl::StatusOr<Response>()> run);

  LocatorCore* core_;
  SessionRegistry* sessions_;
  PeerLimits* limits_;
  MetricsRegistry* metrics_;
  const std::chrono::steady_clock::duration start_timeout_;
  std::atomic<bool> shutting_down_{false};
};

}  // namespace xins::server

#endif  // XINS_SERVER_LOCATOR_SERVICE_H_
