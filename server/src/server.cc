#include "xins/server/server.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <mutex>
#include <thread>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/support/server_interceptor.h>

#include "absl/strings/str_cat.h"
#include "xins/mapstore/snapshot.h"
#include "xins/mapstore/store.h"
#include "xins/server/admin_core.h"
#include "xins/server/admin_service.h"
#include "xins/server/auth.h"
#include "xins/server/checkpoints.h"
#include "xins/server/http_routes.h"
#include "xins/server/http_server.h"
#include "xins/server/http_sessions.h"
#include "xins/server/locator_core.h"
#include "xins/server/locator_service.h"
#include "xins/server/log.h"
#include "xins/server/map_sync.h"
#include "xins/server/metrics.h"
#include "xins/server/redis.h"
#include "xins/server/session_registry.h"
#include "xins/server/status.h"

#ifndef XINS_VERSION
#define XINS_VERSION "dev"
#endif

namespace xins::server {
namespace {

// Counts every finished RPC by method and status code (xins_rpcs_total).
class RpcMetricsInterceptor : public grpc::experimental::Interceptor {
 public:
  RpcMetricsInterceptor(grpc::experimental::ServerRpcInfo* info, MetricsRegistry* metrics)
      : method_(info->method()), metrics_(metrics) {
    if (!method_.empty() && method_[0] == '/') method_.erase(0, 1);
  }
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      metrics_->Add(metric::kRpcs,
                    {{"method", method_}, {"code", GrpcCodeName(methods->GetSendStatus().error_code())}});
    }
    methods->Proceed();
  }

 private:
  std::string method_;
  MetricsRegistry* metrics_;
};

class RpcMetricsFactory : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit RpcMetricsFactory(MetricsRegistry* metrics) : metrics_(metrics) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    return new RpcMetricsInterceptor(info, metrics_);
  }

 private:
  MetricsRegistry* metrics_;
};

std::string GrpcAddress(const HostPort& hp) {
  return hp.host.find(':') != std::string::npos ? absl::StrCat("[", hp.host, "]:", hp.port)
                                                : absl::StrCat(hp.host, ":", hp.port);
}

// Runs SessionRegistry::Sweep (and forgets idle callers' quotas) every few seconds on the
// timer's io_context until it stops.
void ScheduleRegistrySweep(boost::asio::steady_timer* timer, SessionRegistry* registry,
                           PeerLimits* limits) {
  const auto period = std::clamp<std::chrono::seconds>(registry->options().idle_timeout / 4,
                                                       std::chrono::seconds(1),
                                                       std::chrono::seconds(5));
  timer->expires_after(period);
  timer->async_wait([timer, registry, limits](boost::system::error_code ec) {
    if (ec) return;
    registry->Sweep(SessionRegistry::Clock::now());
    limits->Sweep(PeerLimits::Clock::now());
    ScheduleRegistrySweep(timer, registry, limits);
  });
}

// The whole of a PEM file named by `flag`, or FAILED_PRECONDITION saying what to do.
absl::StatusOr<std::string> ReadPemFile(const std::string& path, const char* flag) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  if (in) ss << in.rdbuf();
  if (!in || ss.str().empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "cannot read ", flag, " '", path, "'; give a readable PEM file (e.g. make one with "
        "`openssl req -x509 -newkey rsa:2048 -nodes -subj /CN=localhost -keyout key.pem -out "
        "cert.pem`)"));
  }
  return ss.str();
}

// Builds the snapshot of every published venue's newest version into `cache`, so that the first
// session of a venue does not wait for it (site2's nine floors take about 4 s: the GeoJSON
// import, the corridor junctions and the 150 MB WiFi model). Logs each one, with its time.
void WarmVenueCache(const mapstore::Store* store, mapstore::VenueCache* cache) {
  std::string token;
  do {
    auto page = store->ListVenues(mapstore::Store::kMaxPageSize, token);
    if (!page.ok()) {
      Log(LogLevel::kWarning, "cannot list the venues to load them",
          {{"error", page.status().ToString()}});
      return;
    }
    for (const mapstore::Venue& v : page->venues) {
      if (v.published_version <= 0) continue;
      const auto t0 = std::chrono::steady_clock::now();
      auto venue = cache->Get(v.id, v.published_version);
      const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::steady_clock::now() - t0).count();
      if (venue.ok()) {
        Log(LogLevel::kInfo, "venue loaded",
            {{"venue", v.id}, {"version", std::to_string(v.published_version)},
             {"ms", std::to_string(ms)}});
      } else {
        Log(LogLevel::kWarning, "venue does not load",
            {{"venue", v.id}, {"version", std::to_string(v.published_version)},
             {"error", venue.status().ToString()}});
      }
    }
    token = page->next_page_token;
  } while (!token.empty());
}

// Creates the database file's directory if it is missing.
absl::Status CreateDbDir(const std::string& db_path) {
  const std::filesystem::path db_dir = std::filesystem::path(db_path).parent_path();
  if (!db_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(db_dir, ec);
    if (ec) {
      return absl::FailedPreconditionError(absl::StrCat(
          "cannot create the database directory '", db_dir.string(), "': ", ec.message()));
    }
  }
  return absl::OkStatus();
}

// --record-dir: created if missing, and writable; a warning that recordings are personal data.
absl::Status PrepareRecordDir(const std::string& record_dir) {
  std::error_code ec;
  std::filesystem::create_directories(record_dir, ec);
  if (ec || ::access(record_dir.c_str(), W_OK) != 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "--record-dir '", record_dir, "' is not a writable directory",
        ec ? ": " + ec.message() : ""));
  }
  Log(LogLevel::kWarning, "recording every session's sensor data (personal location data)",
      {{"record_dir", record_dir}});
  return absl::OkStatus();
}

// --tls-cert / --tls-key: gRPC's credentials and the HTTP server's TLS context from the same
// certificate (insecure gRPC and no context without them), checked before anything listens.
absl::Status LoadTls(const ServerOptions& options,
                     std::shared_ptr<grpc::ServerCredentials>* grpc_credentials_out,
                     std::shared_ptr<boost::asio::ssl::context>* http_tls_out) {
  std::shared_ptr<grpc::ServerCredentials>& grpc_credentials = *grpc_credentials_out;
  std::shared_ptr<boost::asio::ssl::context>& http_tls = *http_tls_out;
  grpc_credentials = grpc::InsecureServerCredentials();
  if (options.tls()) {
    auto cert = ReadPemFile(options.tls_cert, "--tls-cert");
    if (!cert.ok()) return cert.status();
    auto key = ReadPemFile(options.tls_key, "--tls-key");
    if (!key.ok()) return key.status();
    auto tls = MakeTlsContext(*cert, *key);
    if (!tls.ok()) {
      return absl::FailedPreconditionError(absl::StrCat(
          tls.status().message(), " (--tls-cert '", options.tls_cert, "', --tls-key '",
          options.tls_key, "')"));
    }
    http_tls = *std::move(tls);
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    grpc_credentials = grpc::SslServerCredentials(ssl);
  }
  return absl::OkStatus();
}

}  // namespace

struct Server::Impl {
  ServerOptions options;
  MetricsRegistry metrics;
  std::unique_ptr<mapstore::Store> store;
  std::unique_ptr<mapstore::VenueCache> venues;
  std::unique_ptr<AdminAuth> auth;
  std::unique_ptr<SessionRegistry> sessions;
  AppKeys keys;                        // the venues' app keys, kept by admin_core
  std::unique_ptr<PeerLimits> limits;  // the callers' quotas
  std::unique_ptr<boost::asio::thread_pool> pool;
  std::unique_ptr<SessionLanes> lanes;
  std::unique_ptr<AdminCore> admin_core;
  std::unique_ptr<AdminService> admin_service;
  std::unique_ptr<LocatorCore> locator_core;
  std::unique_ptr<LocatorService> locator_service;
  std::unique_ptr<grpc::Server> grpc_server;
  int grpc_port = 0;
  std::unique_ptr<Redis> redis;       // --redis: map change announcements
  std::unique_ptr<MapSync> map_sync;  // --map-source: this xinsd is a replica
  std::unique_ptr<Checkpoints> checkpoints;  // --checkpoint-key-file: in Redis

  boost::asio::io_context io;
  std::optional<boost::asio::executor_work_guard<boost::asio::io_context::executor_type>> io_work;
  std::unique_ptr<HttpServer> http;
  std::unique_ptr<HttpSessions> http_sessions;  // its sweep timer runs on `io`
  std::unique_ptr<boost::asio::steady_timer> sweep_timer;  // the registry's, on `io`
  std::thread io_thread;
  int http_port = 0;

  std::atomic<bool> ready{false};
  std::mutex shutdown_mu;
  bool shut_down = false;

  // Start's stages (server.cc).
  // The registry, the worker pool and search lanes, the venue cache, the cores and services.
  void MakeServices(const RegistryOptions& registry_options);
  // The gRPC server on grpc_hp (keepalive, message size, memory quota, reflection, metrics).
  absl::Status StartGrpc(const HostPort& grpc_hp,
                         std::shared_ptr<grpc::ServerCredentials> grpc_credentials);
  // --redis and --map-source: announce map changes (the admin), or copy the maps (a replica),
  // after a first catch-up.
  absl::Status StartFleet();
  // HTTP sessions, the sweep timers and the HTTP server on http_hp, and the io thread.
  absl::Status StartHttp(const HostPort& http_hp, std::chrono::seconds idle_timeout,
                         std::shared_ptr<boost::asio::ssl::context> http_tls);
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Server::~Server() { Shutdown(); }

int Server::grpc_port() const { return impl_->grpc_port; }
int Server::http_port() const { return impl_->http_port; }

absl::Status Server::ReloadAdminToken() { return impl_->auth->Reload(); }


void Server::Impl::MakeServices(const RegistryOptions& registry_options) {
  sessions = std::make_unique<SessionRegistry>(registry_options, &metrics);
  PeerLimitOptions limit_options;
  limit_options.quota = options.quota;
  for (const std::string& block : options.trusted_proxies) {
    limit_options.trusted_proxies.push_back(*Cidr::Parse(block));  // IsValid checked them
  }
  limit_options.require_api_key = options.require_api_key;
  limits = std::make_unique<PeerLimits>(std::move(limit_options), &metrics, &keys);
  const int threads = options.worker_threads > 0
                          ? options.worker_threads
                          : static_cast<int>(kWorkerThreadsPerCore *
                                             std::max(1u, std::thread::hardware_concurrency()));
  pool = std::make_unique<boost::asio::thread_pool>(threads);
  lanes = std::make_unique<SessionLanes>(
      pool.get(), options.search_threads >= 0 ? options.search_threads : threads);
  venues = std::make_unique<mapstore::VenueCache>(store.get(), mapstore::SnapshotOptions());
  admin_core = std::make_unique<AdminCore>(store.get(), sessions.get(), venues.get(), &keys);
  admin_service =
      std::make_unique<AdminService>(admin_core.get(), auth.get(), &metrics, pool.get());
  VenueLoader load_venue = [cache = venues.get()](const std::string& id, int64_t version) {
    return cache->Get(id, version);
  };
  locator_core = std::make_unique<LocatorCore>(store.get(), std::move(load_venue), &metrics,
                                                 lanes.get(), BatchLimits{}, options.record_dir);
  locator_core->RouteFromSessionsOf(sessions.get());
  locator_service = std::make_unique<LocatorService>(
      locator_core.get(), sessions.get(), limits.get(), &metrics,
      std::chrono::seconds(options.start_timeout_s));
}

absl::Status Server::Impl::StartGrpc(const HostPort& grpc_hp,
                                     std::shared_ptr<grpc::ServerCredentials> grpc_credentials) {
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(GrpcAddress(grpc_hp), grpc_credentials, &grpc_port);
  builder.SetMaxReceiveMessageSize(kMaxReceiveMessageBytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, kKeepaliveTimeMs);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, kKeepaliveTimeoutMs);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                             kMinClientPingIntervalMs);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 2);
  grpc::ResourceQuota quota("xinsd");
  quota.Resize(static_cast<size_t>(options.grpc_memory_mib) << 20);
  builder.SetResourceQuota(quota);
  builder.RegisterService(locator_service.get());
  builder.RegisterService(admin_service.get());
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> factories;
  factories.push_back(std::make_unique<RpcMetricsFactory>(&metrics));
  builder.experimental().SetInterceptorCreators(std::move(factories));
  grpc_server = builder.BuildAndStart();
  if (!grpc_server || grpc_port == 0) {
    return absl::UnavailableError(absl::StrCat(
        "cannot listen for gRPC on ", options.grpc_listen,
        " (is another xinsd running? pick another --grpc-listen port)"));
  }
  return absl::OkStatus();
}

absl::Status Server::Impl::StartFleet() {
  std::optional<RedisOptions> redis_options;
  if (!options.redis.empty()) {
    auto hp = ParseHostPort(options.redis);
    if (!hp.ok()) return hp.status();
    redis_options.emplace();
    redis_options->host = hp->host;
    redis_options->port = hp->port;
    if (!options.redis_password_file.empty()) {
      auto password = ReadSecretFile(options.redis_password_file, "Redis password");
      if (!password.ok()) return password.status();
      redis_options->password = *std::move(password);
    }
    redis = std::make_unique<Redis>(*redis_options, &metrics);
  }
  if (!options.checkpoint_key_file.empty()) {
    CheckpointOptions checkpoint_options;
    auto key = ReadSecretFile(options.checkpoint_key_file, "checkpoint key");
    if (!key.ok()) return key.status();
    checkpoint_options.key = *std::move(key);
    checkpoint_options.interval = std::chrono::seconds(options.checkpoint_interval_s);
    checkpoint_options.ttl = std::chrono::seconds(options.session_idle_timeout_s);
    checkpoints = std::make_unique<Checkpoints>(redis.get(), std::move(checkpoint_options),
                                                &metrics);
    LocatorCore::VersionFetcher fetch;
    if (!options.map_source.empty()) {
      fetch = [this](const std::string& venue, int64_t version) {
        return map_sync->EnsureVersion(venue, version);
      };
    }
    locator_core->EnableCheckpoints(checkpoints.get(), std::move(fetch));
  }
  if (options.map_source.empty()) {
    if (redis) {
      admin_core->SetChangeListener([r = redis.get()](const std::string& venue, int64_t version) {
        auto sent = r->Command({"PUBLISH", kMapChannel, MapChangeMessage(venue, version)});
        if (!sent.ok()) {
          Log(LogLevel::kWarning, "map change not announced; the replicas see it at their next "
              "poll", {{"venue", venue}, {"error", std::string(sent.status().message())}});
        }
      });
    }
    return absl::OkStatus();
  }
  admin_core->SetReadOnly(options.map_source);
  MapSyncOptions sync;
  sync.source = options.map_source;
  auto token = ReadSecretFile(options.admin_token_file, "admin token");
  if (!token.ok()) return token.status();
  sync.token = *std::move(token);
  sync.poll = std::chrono::seconds(options.map_poll_s);
  sync.redis = redis_options;
  map_sync = std::make_unique<MapSync>(std::move(sync), admin_core.get(), store.get(), &metrics);
  if (absl::Status st = map_sync->CatchUp(); !st.ok()) {
    Log(LogLevel::kWarning, "first map catch-up failed; serving the local copy, retrying",
        {{"error", std::string(st.message())}});
  }
  map_sync->Start();
  return absl::OkStatus();
}

absl::Status Server::Impl::StartHttp(const HostPort& http_hp,
                                     std::chrono::seconds idle_timeout,
                                     std::shared_ptr<boost::asio::ssl::context> http_tls) {
  HttpSessions::Options http_options;
  http_options.idle_timeout = idle_timeout;
  http_options.start_timeout = std::chrono::seconds(options.start_timeout_s);
  http_sessions = std::make_unique<HttpSessions>(locator_core.get(), sessions.get(),
                                                 limits.get(), http_options);
  http_sessions->StartSweeping(&io);
  sweep_timer = std::make_unique<boost::asio::steady_timer>(io);
  ScheduleRegistrySweep(sweep_timer.get(), sessions.get(), limits.get());
  http = std::make_unique<HttpServer>(
      &io, MakeHttpRouter({&ready, &metrics, auth.get(), admin_core.get(),
                             locator_core.get(), http_sessions.get(), sessions.get(),
                             limits.get(), pool.get()}));
  if (http_tls) http->EnableTls(std::move(http_tls));
  absl::StatusOr<int> listened = http->Listen(http_hp.host, http_hp.port);
  if (!listened.ok()) {
    grpc_server->Shutdown();
    return listened.status();
  }
  http_port = *listened;
  io_work.emplace(io.get_executor());
  io_thread = std::thread([&io = io] { io.run(); });
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<Server>> Server::Start(const ServerOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return absl::InvalidArgumentError(why);
  auto impl = std::make_unique<Impl>();
  Impl& s = *impl;
  s.options = options;
  DeclareServerMetrics(&s.metrics, XINS_VERSION);

  auto auth = AdminAuth::FromFile(options.admin_token_file);
  if (!auth.ok()) return auth.status();
  s.auth = *std::move(auth);
  if (absl::Status st = CreateDbDir(options.db_path); !st.ok()) return st;
  auto store = mapstore::Store::Open(options.db_path);
  if (!store.ok()) return store.status();
  s.store = *std::move(store);

  RegistryOptions registry_options;
  registry_options.max_sessions = options.max_sessions;
  registry_options.max_sessions_per_client = options.max_sessions_per_client;
  registry_options.idle_timeout = std::chrono::seconds(options.session_idle_timeout_s);
  registry_options.max_duration = std::chrono::seconds(options.session_max_duration_s);
  if (!options.record_dir.empty()) {
    if (absl::Status st = PrepareRecordDir(options.record_dir); !st.ok()) return st;
  }
  s.MakeServices(registry_options);
  if (absl::Status keys = s.admin_core->LoadApiKeys(); !keys.ok()) return keys;
  if (absl::Status st = s.StartFleet(); !st.ok()) return st;

  std::shared_ptr<grpc::ServerCredentials> grpc_credentials;
  std::shared_ptr<boost::asio::ssl::context> http_tls;
  if (absl::Status st = LoadTls(options, &grpc_credentials, &http_tls); !st.ok()) return st;
  auto grpc_hp = ParseHostPort(options.grpc_listen);
  if (!grpc_hp.ok()) return grpc_hp.status();
  if (absl::Status st = s.StartGrpc(*grpc_hp, grpc_credentials); !st.ok()) return st;
  auto http_hp = ParseHostPort(options.http_listen);
  if (!http_hp.ok()) return http_hp.status();
  if (absl::Status st = s.StartHttp(*http_hp, registry_options.idle_timeout, std::move(http_tls));
      !st.ok())
    return st;
  // Sessions that start meanwhile wait for (and share) the build of their venue.
  boost::asio::post(*s.pool, [store = s.store.get(), cache = s.venues.get()] {
    WarmVenueCache(store, cache);
  });

  s.ready = true;
  Log(LogLevel::kInfo, "listening",
      {{"grpc", GrpcAddress({grpc_hp->host, s.grpc_port})},
       {"http", absl::StrCat(http_hp->host, ":", s.http_port)},
       {"db", options.db_path},
       {"tls", options.tls() ? "on" : "off"},
       {"map_source", options.map_source.empty() ? "none (this xinsd takes map writes)"
                                                 : options.map_source},
       {"version", XINS_VERSION}});
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::Shutdown() {
  Impl& s = *impl_;
  std::lock_guard<std::mutex> lock(s.shutdown_mu);
  if (s.shut_down) return;
  s.shut_down = true;
  s.ready = false;
  Log(LogLevel::kInfo, "shutting down",
      {{"sessions", std::to_string(s.sessions->size())},
       {"grace_s", std::to_string(s.options.shutdown_grace_s)}});
  if (s.map_sync) s.map_sync->Stop();
  s.locator_service->BeginShutdown();
  s.sessions->TerminateAll(
      absl::UnavailableError("server is shutting down; reconnect to another instance or retry"));
  s.grpc_server->Shutdown(std::chrono::system_clock::now() +
                          std::chrono::seconds(s.options.shutdown_grace_s));
  s.http->Stop();
  s.io_work.reset();
  s.io.stop();
  if (s.io_thread.joinable()) s.io_thread.join();
  // Sessions still registered (detached ones, or streams gRPC cancelled at the deadline) end
  // now, while the pools run: their queues' tasks finish, and their device state is written on
  // the worker pool.
  s.sessions->Clear();
  s.lanes->Drain();
  s.pool->join();
  if (s.checkpoints) s.checkpoints->Stop();  // after the last write it was given
  Log(LogLevel::kInfo, "stopped");
}

}  // namespace xins::server
