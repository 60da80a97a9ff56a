// TrackClient (xins_client) against the real server in-process on port 0, through a TCP proxy
// on a real socket that the test cuts to drop the connection mid-session.
#include "xins/client/track_client.h"

#include <gtest/gtest.h>

#include <atomic>
#include <boost/asio.hpp>
#include <cmath>
#include <list>
#include <mutex>
#include <set>
#include <thread>

#include "square_venue.h"
#include "xins/server/server.h"
#include "xins/v1/admin.grpc.pb.h"

namespace xins::client {
namespace {

using testing_venue::Batch;

namespace asio = boost::asio;
using asio::ip::tcp;

constexpr char kToken[] = "track-client-test-token-0123456789";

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

class TrackClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/track_client_test_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    auto s = server::Server::Start(testing_venue::TestServerOptions(dir_, kToken));
    ASSERT_TRUE(s.ok()) << s.status();
    server_ = *std::move(s);
    testing_venue::SeedSquareVenue(server_->grpc_port(), kToken);
    proxy_ = std::make_unique<Proxy>(server_->grpc_port());
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(proxy_->port()),
                                   grpc::InsecureChannelCredentials());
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

TEST_F(TrackClientTest, SharedRequestsAreSentAsTheyAreAndResentAfterACut) {
  // The load-test path: requests built once, sent by reference; after a cut the unanswered
  // ones are resent from the same objects, which stay as they were.
  std::vector<std::shared_ptr<const v1::TrackRequest>> requests;
  for (uint64_t seq = 1; seq <= 6; ++seq) {
    auto r = std::make_shared<v1::TrackRequest>();
    *r->mutable_batch() = Batch(seq, /*wifi=*/seq <= 2);
    requests.push_back(std::move(r));
  }
  const std::string before = requests[4]->SerializeAsString();
  Seen seen;
  grpc::Status st;
  auto client = TrackClient::Start(channel_, Start(), seen.Callbacks(), &st);
  ASSERT_TRUE(client) << st.error_message();
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(client->Send(requests[k]).ok());
  ASSERT_TRUE(WaitFor([&] { return seen.Has(3); }));
  proxy_->Cut();
  for (int k = 3; k < 6; ++k) {
    st = client->Send(requests[k]);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  st = client->Finish();
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_GE(client->reconnects(), 1);
  for (uint64_t seq = 1; seq <= 6; ++seq) EXPECT_TRUE(seen.answered.count(seq)) << seq;
  EXPECT_EQ(requests[4]->SerializeAsString(), before);
  // A request without a batch is refused before anything is sent.
  auto other = TrackClient::Start(channel_, Start(), seen.Callbacks(), &st);
  ASSERT_TRUE(other) << st.error_message();
  EXPECT_EQ(other->Send(std::make_shared<v1::TrackRequest>()).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(other->Send(nullptr).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(other->Finish().ok());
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
