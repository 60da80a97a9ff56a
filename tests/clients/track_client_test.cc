// TrackClient (xins_client) against the real server in-process on port 0, through a TCP proxy
// on a real socket that the test cuts to drop the connection mid-session.
#include "xins/client/track_client.h"

#include <gtest/gtest.h>

#include <atomic>
#include <boost/asio.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <list>
#include <mutex>
#include <set>
#include <thread>

#include "xins/server/server.h"
#include "xins/v1/admin.grpc.pb.h"

namespace xins::client {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;

constexpr char kToken[] = "track-client-test-token-0123456789";
constexpr int64_t kT0 = 1'700'000'000'000'000;

// Forwards 127.0.0.1:port() to the server; Cut() drops every open connection (the listener
// stays, so the client can reconnect).
class Proxy {
 public:
  explicit Proxy(int target_port)
      : target_(asio::ip::make_address("127.0.0.1"), target_port),
        acceptor_(io_, tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0)) {
    Accept();
    thread_ = std::thread([this] { io_.run(); });
  }
  ~Proxy() {
    io_.stop();
    thread_.join();
  }
  int port() const { return acceptor_.local_endpoint().port(); }
  void Cut() {
    asio::post(io_, [this] {
      for (auto& s : sockets_) {
        boost::system::error_code ec;
        s->close(ec);
      }
      sockets_.clear();
      ++cuts_;
    });
    while (cuts_ == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }

 private:
  void Accept() {
    acceptor_.async_accept([this](boost::system::error_code ec, tcp::socket client) {
      if (ec) return;
      auto down = std::make_shared<tcp::socket>(std::move(client));
      auto up = std::make_shared<tcp::socket>(io_);
      up->connect(target_, ec);
      if (!ec) {
        sockets_.push_back(down);
        sockets_.push_back(up);
        Pump(down, up);
        Pump(up, down);
      }
      Accept();
    });
  }
  void Pump(std::shared_ptr<tcp::socket> from, std::shared_ptr<tcp::socket> to) {
    auto buf = std::make_shared<std::array<char, 16384>>();
    from->async_read_some(asio::buffer(*buf), [this, from, to, buf](boost::system::error_code ec,
                                                                    size_t n) {
      if (ec) {
        boost::system::error_code ignored;
        to->close(ignored);
        return;
      }
      asio::async_write(*to, asio::buffer(*buf, n),
                        [this, from, to, buf](boost::system::error_code ec, size_t) {
                          if (!ec) Pump(from, to);
                        });
    });
  }

  asio::io_context io_;
  tcp::endpoint target_;
  tcp::acceptor acceptor_;
  std::list<std::shared_ptr<tcp::socket>> sockets_;  // on io_ only
  std::atomic<int> cuts_{0};
  std::thread thread_;
};

// Four APs near the corners of a 20 m x 20 m floor; RSSI by log-distance path loss.
const std::vector<std::pair<std::string, std::pair<double, double>>> kAps = {
    {"02:00:00:00:00:01", {1, 1}},
    {"02:00:00:00:00:02", {19, 1}},
    {"02:00:00:00:00:03", {19, 19}},
    {"02:00:00:00:00:04", {1, 19}}};

v1::WifiScan Scan(double x, double y, int64_t t_us) {
  v1::WifiScan scan;
  scan.set_t_us(t_us);
  for (const auto& [bssid, xy] : kAps) {
    auto* ap = scan.add_aps();
    ap->set_bssid(bssid);
    const double d = std::max(1.0, std::hypot(x - xy.first, y - xy.second));
    ap->set_rssi_dbm(static_cast<int>(std::lround(-35 - 25 * std::log10(d))));
    ap->set_frequency_mhz(2437);
  }
  return scan;
}

v1::SensorBatch Batch(uint64_t seq, bool wifi = true) {
  v1::SensorBatch b;
  b.set_seq(seq);
  const int64_t t = kT0 + static_cast<int64_t>(seq - 1) * 200'000;
  for (int i = 0; i < 10; ++i) {
    auto* a = b.add_accelerometer();
    a->set_t_us(t + i * 20'000);
    a->set_z(9.81f);
    auto* g = b.add_gyroscope();
    g->set_t_us(t + i * 20'000);
  }
  if (wifi) *b.add_wifi() = Scan(5, 5, t + 199'000);
  return b;
}

class TrackClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/track_client_test_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    std::ofstream(dir_ + "/token") << kToken << "\n";
    server::ServerOptions o;
    o.db_path = dir_ + "/xins.db";
    o.admin_token_file = dir_ + "/token";
    o.grpc_listen = "127.0.0.1:0";
    o.http_listen = "127.0.0.1:0";
    o.worker_threads = 2;
    o.shutdown_grace_s = 1;
    auto s = server::Server::Start(o);
    ASSERT_TRUE(s.ok()) << s.status();
    server_ = *std::move(s);
    SeedVenue();
    proxy_ = std::make_unique<Proxy>(server_->grpc_port());
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(proxy_->port()),
                                   grpc::InsecureChannelCredentials());
  }

  void SeedVenue() {
    auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->grpc_port()),
                                       grpc::InsecureChannelCredentials());
    auto admin = v1::MapAdmin::NewStub(channel);
    auto call = [&](auto method, const auto& req, auto* resp) {
      grpc::ClientContext ctx;
      ctx.AddMetadata("authorization", std::string("Bearer ") + kToken);
      grpc::Status st = (admin.get()->*method)(&ctx, req, resp);
      ASSERT_TRUE(st.ok()) << st.error_message();
    };
    v1::CreateVenueRequest cv;
    cv.mutable_venue()->set_id("mall");
    cv.mutable_venue()->set_name("Mall");
    v1::Venue venue;
    call(&v1::MapAdmin::Stub::CreateVenue, cv, &venue);
    v1::PutFloorRequest pf;
    pf.mutable_floor()->set_venue_id("mall");
    pf.mutable_floor()->set_name("F1");
    pf.mutable_floor()->set_geojson(
        R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{"type":"floor"},
        "geometry":{"type":"Polygon","coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}}]})");
    pf.mutable_floor()->mutable_extent()->set_width_m(20);
    pf.mutable_floor()->mutable_extent()->set_height_m(20);
    v1::Floor floor;
    call(&v1::MapAdmin::Stub::PutFloor, pf, &floor);

    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", std::string("Bearer ") + kToken);
    v1::UploadSurveyResponse uploaded;
    auto writer = admin->UploadSurvey(&ctx, &uploaded);
    v1::UploadSurveyRequest header;
    header.mutable_header()->set_venue_id("mall");
    header.mutable_header()->set_source("synthetic");
    ASSERT_TRUE(writer->Write(header));
    v1::UploadSurveyRequest chunk;
    int64_t t = kT0;
    for (int x = 1; x < 20; x += 2) {
      for (int y = 1; y < 20; y += 2) {
        for (int k = 0; k < 2; ++k) {
          auto* fp = chunk.mutable_chunk()->add_fingerprints();
          fp->set_floor("F1");
          fp->set_x_m(x);
          fp->set_y_m(y);
          fp->set_position_sigma_m(0.5);
          *fp->mutable_wifi() = Scan(x, y, t += 1'000'000);
        }
      }
    }
    ASSERT_TRUE(writer->Write(chunk));
    ASSERT_TRUE(writer->WritesDone());
    grpc::Status st = writer->Finish();
    ASSERT_TRUE(st.ok()) << st.error_message();
    v1::PublishRequest pub;
    pub.set_venue_id("mall");
    v1::MapVersion published;
    call(&v1::MapAdmin::Stub::Publish, pub, &published);
  }

  v1::TrackStart Start() {
    v1::TrackStart s;
    s.set_venue_id("mall");
    s.set_device_id("track-client-test");
    return s;
  }

  std::string dir_;
  std::unique_ptr<server::Server> server_;
  std::unique_ptr<Proxy> proxy_;
  std::shared_ptr<grpc::Channel> channel_;
};

struct Seen {
  std::mutex mu;
  std::vector<v1::TrackStarted> started;
  std::set<uint64_t> answered;
  TrackClient::Callbacks Callbacks() {
    TrackClient::Callbacks cb;
    cb.on_started = [this](const v1::TrackStarted& s) {
      std::lock_guard<std::mutex> lock(mu);
      started.push_back(s);
    };
    cb.on_estimate = [this](const v1::TrackEstimate& e) {
      std::lock_guard<std::mutex> lock(mu);
      answered.insert(e.batch_seq());
    };
    return cb;
  }
  bool Has(uint64_t seq) {
    std::lock_guard<std::mutex> lock(mu);
    return answered.count(seq) > 0;
  }
};

bool WaitFor(const std::function<bool()>& pred) {
  for (int i = 0; i < 2000 && !pred(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

TEST_F(TrackClientTest, AStreamWithoutBreaksStartsSendsAndFinishes) {
  Seen seen;
  grpc::Status st;
  auto client = TrackClient::Start(channel_, Start(), seen.Callbacks(), &st);
  ASSERT_TRUE(client) << st.error_message();
  EXPECT_EQ(client->started().session_id().size(), 32u);
  for (uint64_t seq = 1; seq <= 5; ++seq) ASSERT_TRUE(client->Send(Batch(seq)).ok());
  st = client->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(client->reconnects(), 0);
  EXPECT_EQ(seen.answered, (std::set<uint64_t>{1, 2, 3, 4, 5}));
}

TEST_F(TrackClientTest, ACutConnectionIsResumedAndEveryBatchAnswered) {
  Seen seen;
  grpc::Status st;
  auto client = TrackClient::Start(channel_, Start(), seen.Callbacks(), &st);
  ASSERT_TRUE(client) << st.error_message();
  const std::string id = client->started().session_id();
  for (uint64_t seq = 1; seq <= 3; ++seq) ASSERT_TRUE(client->Send(Batch(seq)).ok());
  ASSERT_TRUE(WaitFor([&] { return seen.Has(3); }));

  proxy_->Cut();
  // The next sends notice the break, reconnect through the proxy and resume. No WiFi from
  // here on: only the resumed filter state can place these batches.
  for (uint64_t seq = 4; seq <= 8; ++seq) {
    st = client->Send(Batch(seq, /*wifi=*/false));
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  st = client->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_GE(client->reconnects(), 1);
  ASSERT_GE(seen.started.size(), 2u);
  EXPECT_FALSE(seen.started.front().resumed());
  EXPECT_TRUE(seen.started.back().resumed());
  EXPECT_EQ(seen.started.back().session_id(), id);
  for (uint64_t seq = 1; seq <= 8; ++seq) EXPECT_TRUE(seen.answered.count(seq)) << seq;
}

TEST_F(TrackClientTest, AnUnknownVenueIsAFinalStatus) {
  Seen seen;
  v1::TrackStart start = Start();
  start.set_venue_id("nowhere");
  grpc::Status st;
  auto client = TrackClient::Start(channel_, start, seen.Callbacks(), &st);
  EXPECT_FALSE(client);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(TrackClientTest, AServerThatIsGoneGivesUnavailableAfterTheRetries) {
  Seen seen;
  grpc::Status st;
  TrackClient::Options options;
  options.max_reconnects = 2;
  options.initial_backoff = std::chrono::milliseconds(20);
  auto client = TrackClient::Start(channel_, Start(), seen.Callbacks(), options, &st);
  ASSERT_TRUE(client) << st.error_message();
  ASSERT_TRUE(client->Send(Batch(1)).ok());
  server_->Shutdown();
  proxy_->Cut();
  grpc::Status last;
  for (uint64_t seq = 2; seq <= 4 && last.ok(); ++seq) last = client->Send(Batch(seq));
  if (last.ok()) last = client->Finish();
  EXPECT_EQ(last.error_code(), grpc::StatusCode::UNAVAILABLE) << last.error_message();
}

}  // namespace
}  // namespace xins::client
