// xins.v1.Locator over gRPC (callback API).
//
// Track: one ServerBidiReactor per stream. The first message must be a start; it is checked
// on the worker pool (the store lookup may block), the session is registered, pinned to the
// venue's published map version (its immutable engine::Venue snapshot), and TrackStarted is
// written. Each batch is validated and converted on the gRPC thread (cheap), then processed
// by the session's engine::SessionEngine on the session's strand of the worker pool, so gRPC
// threads never run filter work and a session's batches run in order, one at a time.
//
// Back-pressure: at most kMaxPendingBatches batches wait for the engine and at most
// kMaxQueuedWrites responses wait for the client; beyond either, the reactor stops reading,
// so gRPC flow control slows the client down. Memory per stream stays bounded.
// Locate: UNIMPLEMENTED until the WiFi heat maps are served.
#ifndef XINS_SERVER_LOCATOR_SERVICE_H_
#define XINS_SERVER_LOCATOR_SERVICE_H_

#include <atomic>
#include <functional>
#include <memory>

#include <boost/asio/thread_pool.hpp>

#include "xins/engine/map/venue.h"
#include "xins/mapstore/store.h"
#include "xins/server/convert.h"
#include "xins/server/metrics.h"
#include "xins/server/session_registry.h"
#include "xins/v1/locator.grpc.pb.h"

namespace xins::server {

// Loads the immutable snapshot of a published venue version (cached by the map store).
using VenueLoader = std::function<absl::StatusOr<std::shared_ptr<const engine::Venue>>(
    const std::string& venue_id, int64_t version)>;

class LocatorService final : public v1::Locator::CallbackService {
 public:
  static constexpr int kMaxPendingBatches = 8;
  static constexpr size_t kMaxQueuedWrites = 64;

  LocatorService(mapstore::Store* store, VenueLoader venues, SessionRegistry* sessions,
                 MetricsRegistry* metrics, boost::asio::thread_pool* pool,
                 BatchLimits limits = {})
      : store_(store),
        venues_(std::move(venues)),
        sessions_(sessions),
        metrics_(metrics),
        pool_(pool),
        limits_(limits) {}

  grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse>* Track(
      grpc::CallbackServerContext* ctx) override;

  // From now on new Track streams are refused with UNAVAILABLE.
  void BeginShutdown() { shutting_down_ = true; }

 private:
  friend class TrackReactor;
  mapstore::Store* store_;
  VenueLoader venues_;
  SessionRegistry* sessions_;
  MetricsRegistry* metrics_;
  boost::asio::thread_pool* pool_;
  const BatchLimits limits_;
  std::atomic<bool> shutting_down_{false};
};

}  // namespace xins::server

#endif  // XINS_SERVER_LOCATOR_SERVICE_H_
