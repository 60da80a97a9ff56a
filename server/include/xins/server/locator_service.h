// xins.v1.Locator over gRPC (callback API).
//
// Track: one ServerBidiReactor per stream. The first message must be a start; it is checked
// on the worker pool (the store lookup may block), the session is registered, pinned to the
// venue's published map version, and TrackStarted is written. Writes go through a queue with
// one write in flight. Sensor batches answer UNIMPLEMENTED in this build: the engine is not
// wired in yet, and no estimate is ever faked.
// Locate: UNIMPLEMENTED until the WiFi heat maps exist.
#ifndef XINS_SERVER_LOCATOR_SERVICE_H_
#define XINS_SERVER_LOCATOR_SERVICE_H_

#include <atomic>

#include <boost/asio/thread_pool.hpp>

#include "xins/mapstore/store.h"
#include "xins/server/metrics.h"
#include "xins/server/session_registry.h"
#include "xins/v1/locator.grpc.pb.h"

namespace xins::server {

class LocatorService final : public v1::Locator::CallbackService {
 public:
  LocatorService(mapstore::Store* store, SessionRegistry* sessions, MetricsRegistry* metrics,
                 boost::asio::thread_pool* pool)
      : store_(store), sessions_(sessions), metrics_(metrics), pool_(pool) {}

  grpc::ServerBidiReactor<v1::TrackRequest, v1::TrackResponse>* Track(
      grpc::CallbackServerContext* ctx) override;

  // From now on new Track streams are refused with UNAVAILABLE.
  void BeginShutdown() { shutting_down_ = true; }

 private:
  friend class TrackReactor;
  mapstore::Store* store_;
  SessionRegistry* sessions_;
  MetricsRegistry* metrics_;
  boost::asio::thread_pool* pool_;
  std::atomic<bool> shutting_down_{false};
};

}  // namespace xins::server

#endif  // XINS_SERVER_LOCATOR_SERVICE_H_
