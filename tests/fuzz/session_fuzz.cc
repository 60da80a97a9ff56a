// Fuzz target: a session engine fed arbitrary decoded TrackRequests, the way Locator.Track
// feeds it (server/src/locator_service.cc): the input is a stream of length-delimited
// xins.v1.TrackRequest messages; the first must be a start (checked by ValidateStart; its
// venue is pinned to the fuzz venue so the engine runs), the rest batches, each converted
// under the service's limits and run through LocatorCore::PostBatch (the session's queue, its
// search lane when the engine may search; each awaited in turn) on a real SQLite store
// holding site2 F1 (fuzz_venue.h). Checked: every estimate is on a floor of the venue, with
// finite position, heading and uncertainty.
#include <cmath>
#include <cstdint>
#include <future>

#include "fuzz_check.h"
#include "fuzz_venue.h"
#include "xins/v1/locator.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  xins::fuzz::FuzzVenue& venue = xins::fuzz::SharedVenue();
  auto requests = xins::fuzz::ParseDelimited<xins::v1::TrackRequest>(data, size, 64);
  if (requests.empty() || !requests[0].has_start()) return 0;
  xins::v1::TrackStart start = requests[0].start();
  start.set_venue_id(xins::fuzz::kVenueId);
  if (!xins::server::ValidateStart(start).ok()) return 0;
  auto started = venue.locator->StartSession(start);
  // A well-formed start fails only on a destination the venue does not have.
  if (!started.ok() && start.has_destination()) return 0;
  XINS_FUZZ_CHECK(started.ok(), started.status().ToString());
  for (size_t i = 1; i < requests.size(); ++i) {
    if (!requests[i].has_batch()) break;  // the service ends the stream here
    xins::engine::SensorBatchInput input;
    std::vector<xins::v1::TrackWarning> warnings;
    std::optional<xins::server::DestinationChange> change;
    if (!venue.locator->ConvertBatch(requests[i].batch(), &input, &warnings, &change).ok()) break;
    std::promise<xins::server::BatchResult> done;
    venue.locator->PostBatch(started->session, std::move(input), std::nullopt, std::move(change),
                             [&](xins::server::BatchResult r) { done.set_value(std::move(r)); });
    const xins::server::BatchResult result = done.get_future().get();
    for (const auto& e : result.estimates) {
      const auto& est = e.estimate();
      XINS_FUZZ_CHECK(est.floor() == xins::fuzz::kFloor, est.floor());
      XINS_FUZZ_CHECK(std::isfinite(est.x_m()) && std::isfinite(est.y_m()) &&
                          std::isfinite(est.heading_deg()) && std::isfinite(est.uncertainty_m()) &&
                          est.uncertainty_m() >= 0,
                      est.ShortDebugString());
    }
  }
  return 0;
}
