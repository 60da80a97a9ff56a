#include "xins/server/map_sync.h"

#include <map>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "xins/server/log.h"
#include "xins/server/peer_limits.h"  // Sha256Hex
#include "xins/v1/admin.grpc.pb.h"

namespace xins::server {
namespace {

// How soon a failed catch-up, or a lost subscription, is tried again.
constexpr std::chrono::seconds kRetry{2};
// The longest the thread waits in one step, so that Stop is quick.
constexpr std::chrono::milliseconds kStep{1000};

bool IsChannelMessage(const RedisReply& r) {
  return r.type == RedisReply::Type::kArray && r.elements.size() == 3 &&
         r.elements[0].str == "message";
}

}  // namespace

std::string MapChangeMessage(const std::string& venue_id, int64_t version) {
  if (version < 0) return nlohmann::json{{"venue", venue_id}, {"keys", "changed"}}.dump();
  return nlohmann::json{{"venue", venue_id}, {"version", version}}.dump();
}

struct MapSync::Source {
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::MapAdmin::Stub> stub;
};

MapSync::MapSync(MapSyncOptions options, AdminCore* core, const mapstore::Store* store,
                 MetricsRegistry* metrics)
    : options_(std::move(options)), core_(core), store_(store), metrics_(metrics) {
  source_ = std::make_unique<Source>();
  source_->channel = grpc::CreateChannel(options_.source, grpc::InsecureChannelCredentials());
  source_->stub = v1::MapAdmin::NewStub(source_->channel);
  metrics_->Set(metric::kMapSourceUp, {}, 0);
}

MapSync::~MapSync() { Stop(); }

void MapSync::Authorize(grpc::ClientContext* ctx) const {
  ctx->set_deadline(std::chrono::system_clock::now() + options_.call_timeout);
  ctx->AddMetadata("authorization", "Bearer " + options_.token);
}

absl::Status MapSync::Pull(const std::string& venue_id, int64_t version) {
  const auto t0 = std::chrono::steady_clock::now();
  grpc::ClientContext ctx;
  Authorize(&ctx);
  v1::ExportVersionRequest req;
  req.set_venue_id(venue_id);
  req.set_version(version);
  auto reader = source_->stub->ExportVersion(&ctx, req);
  std::string encoded;
  int64_t total = -1;
  std::string sha256;
  v1::ExportVersionChunk chunk;
  bool overrun = false;
  while (reader->Read(&chunk)) {
    if (total < 0) total = chunk.total_bytes();
    if (static_cast<int64_t>(encoded.size() + chunk.data().size()) > total) {
      overrun = true;
      ctx.TryCancel();
      break;
    }
    encoded += chunk.data();
    if (!chunk.sha256().empty()) sha256 = chunk.sha256();
  }
  const grpc::Status finished = reader->Finish();
  auto fail = [&](const std::string& why) {
    metrics_->Add(metric::kMapPulls, {{"result", "error"}});
    return absl::UnavailableError(absl::StrCat("copying venue '", venue_id, "' version ",
                                               version, " from ", options_.source, ": ", why));
  };
  if (overrun) return fail(absl::StrCat("more data than the announced ", total, " bytes"));
  if (!finished.ok()) return fail(finished.error_message());
  if (static_cast<int64_t>(encoded.size()) != total || sha256 != Sha256Hex(encoded)) {
    return fail(absl::StrCat("the export is damaged (", encoded.size(), " of ", total,
                             " bytes, or a SHA-256 mismatch)"));
  }
  v1::VersionExport exported;
  if (!exported.ParseFromString(encoded) || exported.venue().id() != venue_id ||
      exported.version().version() != version) {
    return fail("the export does not decode as that version");
  }
  if (absl::Status st = core_->ImportVersion(exported); !st.ok()) {
    return fail(std::string(st.message()));
  }
  metrics_->Add(metric::kMapPulls, {{"result", "ok"}});
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                      std::chrono::steady_clock::now() - t0).count();
  Log(LogLevel::kInfo, "map version copied",
      {{"venue", venue_id}, {"version", std::to_string(version)},
       {"bytes", std::to_string(encoded.size())}, {"ms", std::to_string(ms)},
       {"source", options_.source}});
  return absl::OkStatus();
}

absl::Status MapSync::CatchUp() {
  std::lock_guard<std::mutex> lock(catch_up_mu_);
  std::map<std::string, int64_t> remote;  // venue -> its newest version
  std::string token;
  do {
    grpc::ClientContext ctx;
    Authorize(&ctx);
    v1::ListVenuesRequest req;
    req.set_page_size(static_cast<int32_t>(mapstore::Store::kMaxPageSize));
    req.set_page_token(token);
    v1::ListVenuesResponse page;
    const grpc::Status st = source_->stub->ListVenues(&ctx, req, &page);
    if (!st.ok()) {
      metrics_->Set(metric::kMapSourceUp, {}, 0);
      return absl::UnavailableError(absl::StrCat("cannot list the venues of the map source ",
                                                 options_.source, ": ", st.error_message()));
    }
    for (const v1::Venue& v : page.venues()) remote[v.id()] = v.published_version();
    token = page.next_page_token();
  } while (!token.empty());
  metrics_->Set(metric::kMapSourceUp, {}, 1);

  absl::Status first;
  for (const auto& [id, version] : remote) {
    if (version <= 0) continue;
    auto local = store_->GetVenue(id);
    if (local.ok() && local->published_version >= version) continue;
    if (absl::Status st = Pull(id, version); !st.ok() && first.ok()) first = st;
  }
  // Venues the source deleted.
  std::vector<std::string> gone;
  token.clear();
  do {
    auto page = store_->ListVenues(mapstore::Store::kMaxPageSize, token);
    if (!page.ok()) return page.status();
    for (const mapstore::Venue& v : page->venues) {
      if (!remote.count(v.id)) gone.push_back(v.id);
    }
    token = page->next_page_token;
  } while (!token.empty());
  for (const std::string& id : gone) {
    if (absl::Status st = core_->RemoveVenue(id); !st.ok() && first.ok()) first = st;
    metrics_->Add(metric::kMapPulls, {{"result", "removed"}});
  }
  // The app keys, after the venues they belong to.
  grpc::ClientContext ctx;
  Authorize(&ctx);
  v1::ExportApiKeysResponse keys;
  const grpc::Status got = source_->stub->ExportApiKeys(&ctx, v1::ExportApiKeysRequest(), &keys);
  absl::Status copied =
      got.ok() ? core_->ImportApiKeys(keys)
               : absl::UnavailableError(absl::StrCat("cannot copy the app keys of ",
                                                     options_.source, ": ", got.error_message()));
  if (!copied.ok() && first.ok()) first = copied;
  return first;
}

absl::Status MapSync::EnsureVersion(const std::string& venue_id, int64_t version) {
  std::lock_guard<std::mutex> lock(catch_up_mu_);
  auto versions = store_->ListVersions(venue_id);
  if (versions.ok()) {
    for (const mapstore::MapVersion& v : *versions) {
      if (v.version == version) return absl::OkStatus();
    }
  }
  return Pull(venue_id, version);
}

void MapSync::Start() {
  thread_ = std::thread([this] { Run(); });
}

void MapSync::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  stop_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void MapSync::Run() {
  using Clock = std::chrono::steady_clock;
  std::unique_ptr<RedisConnection> subscription;
  Clock::time_point next_poll = Clock::now() + options_.poll;
  Clock::time_point next_subscribe = Clock::now();
  std::string last_error;  // logged once per different failure
  auto catch_up = [&] {
    absl::Status st = CatchUp();
    next_poll = Clock::now() + (st.ok() ? options_.poll : std::min(options_.poll, kRetry));
    const std::string error = st.ok() ? "" : std::string(st.message());
    if (error != last_error) {
      if (st.ok()) {
        Log(LogLevel::kInfo, "maps caught up with the source", {{"source", options_.source}});
      } else {
        Log(LogLevel::kWarning, "map catch-up failed; serving the local copy, retrying",
            {{"error", error}});
      }
      last_error = error;
    }
  };
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopping_) return;
    }
    bool changed = false;
    if (options_.redis && !subscription && Clock::now() >= next_subscribe) {
      auto opened = RedisConnection::Open(*options_.redis);
      absl::Status st = opened.status();
      if (opened.ok()) st = (*opened)->Command({"SUBSCRIBE", kMapChannel}).status();
      if (st.ok()) {
        subscription = *std::move(opened);
        Log(LogLevel::kInfo, "listening for map changes", {{"channel", kMapChannel}});
        changed = true;  // messages may have been missed meanwhile
      } else {
        next_subscribe = Clock::now() + kRetry;
      }
    }
    if (subscription) {
      auto message = subscription->Next(kStep);
      if (!message.ok()) {
        Log(LogLevel::kWarning, "map change notifications lost; polling the source until redis "
            "is back", {{"error", std::string(message.status().message())}});
        subscription.reset();
        next_subscribe = Clock::now() + kRetry;
      } else if (*message && IsChannelMessage(**message)) {
        changed = true;
      }
    } else {
      std::unique_lock<std::mutex> lock(mu_);
      stop_cv_.wait_for(lock, kStep, [this] { return stopping_; });
    }
    if (changed || Clock::now() >= next_poll) catch_up();
  }
}

}  // namespace xins::server
