// The real server (gRPC + HTTP + SQLite file) in-process on port 0, driven by the generated
// C++ stubs over a real socket.
#include "xins/server/server.h"

#include <filesystem>
#include <fstream>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "xins/v1/admin.grpc.pb.h"
#include "xins/v1/locator.grpc.pb.h"

namespace xins::server {
namespace {

constexpr char kToken[] = "test-token-0123456789abcdef";

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/server_test_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    std::ofstream(dir_ + "/token") << kToken << "\n";
    options_.db_path = dir_ + "/db/xins.db";  // the directory is created by the server
    options_.admin_token_file = dir_ + "/token";
    options_.grpc_listen = "127.0.0.1:0";
    options_.http_listen = "127.0.0.1:0";
    options_.worker_threads = 2;
    options_.shutdown_grace_s = 2;
    StartServer();
  }

  void StartServer() {
    auto server = Server::Start(options_);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->grpc_port()),
                                       grpc::InsecureChannelCredentials());
    admin_ = v1::MapAdmin::NewStub(channel);
    locator_ = v1::Locator::NewStub(channel);
  }

  void Authorize(grpc::ClientContext* ctx) {
    ctx->AddMetadata("authorization", std::string("Bearer ") + kToken);
  }

  grpc::Status PutFloor(const std::string& venue, const std::string& name,
                        const std::string& geojson) {
    grpc::ClientContext ctx;
    Authorize(&ctx);
    v1::PutFloorRequest req;
    req.mutable_floor()->set_venue_id(venue);
    req.mutable_floor()->set_name(name);
    req.mutable_floor()->set_geojson(geojson);
    req.mutable_floor()->mutable_extent()->set_width_m(20);
    req.mutable_floor()->mutable_extent()->set_height_m(20);
    v1::Floor floor;
    return admin_->PutFloor(&ctx, req, &floor);
  }

  // A 20 m x 20 m floor (lon/lat square mapped onto the extent) with a 4 m x 4 m shop inside.
  static std::string SquareFloorGeoJson() {
    return R"({"type":"FeatureCollection","features":[
      {"type":"Feature","properties":{"type":"floor"},"geometry":{"type":"Polygon",
       "coordinates":[[[0,0],[0.0002,0],[0.0002,0.0002],[0,0.0002],[0,0]]]}},
      {"type":"Feature","properties":{"type":"shop"},"geometry":{"type":"Polygon",
       "coordinates":[[[0.00008,0.00008],[0.00012,0.00008],[0.00012,0.00012],
                       [0.00008,0.00012],[0.00008,0.00008]]]}}]})";
  }

  grpc::Status CreateVenue(const std::string& id, bool publish) {
    grpc::ClientContext ctx;
    Authorize(&ctx);
    v1::CreateVenueRequest req;
    req.mutable_venue()->set_id(id);
    req.mutable_venue()->set_name("Venue " + id);
    v1::Venue venue;
    grpc::Status st = admin_->CreateVenue(&ctx, req, &venue);
    if (!st.ok() || !publish) return st;
    st = PutFloor(id, "F1", SquareFloorGeoJson());
    if (!st.ok()) return st;
    grpc::ClientContext pctx;
    Authorize(&pctx);
    v1::PublishRequest preq;
    preq.set_venue_id(id);
    v1::MapVersion version;
    return admin_->Publish(&pctx, preq, &version);
  }

  static v1::TrackRequest Start(const std::string& venue) {
    v1::TrackRequest r;
    r.mutable_start()->set_venue_id(venue);
    r.mutable_start()->set_device_id("device-1");
    r.mutable_start()->set_device_model("Test Phone");
    return r;
  }

  std::string dir_;
  ServerOptions options_;
  std::unique_ptr<Server> server_;
  std::unique_ptr<v1::MapAdmin::Stub> admin_;
  std::unique_ptr<v1::Locator::Stub> locator_;
};

TEST_F(ServerTest, AdminCallsNeedTheBearerToken) {
  v1::ListVenuesResponse resp;
  {
    grpc::ClientContext ctx;
    EXPECT_EQ(admin_->ListVenues(&ctx, {}, &resp).error_code(), grpc::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer wrong-token-0123456789");
    EXPECT_EQ(admin_->ListVenues(&ctx, {}, &resp).error_code(), grpc::UNAUTHENTICATED);
  }
  grpc::ClientContext ctx;
  Authorize(&ctx);
  EXPECT_TRUE(admin_->ListVenues(&ctx, {}, &resp).ok());
}

TEST_F(ServerTest, VenueCrudOverGrpc) {
  ASSERT_TRUE(CreateVenue("mall", false).ok());
  EXPECT_EQ(CreateVenue("mall", false).error_code(), grpc::ALREADY_EXISTS);
  EXPECT_EQ(CreateVenue("Bad/Id", false).error_code(), grpc::INVALID_ARGUMENT);

  grpc::ClientContext gctx;
  Authorize(&gctx);
  v1::GetVenueRequest get;
  get.set_venue_id("mall");
  v1::Venue venue;
  ASSERT_TRUE(admin_->GetVenue(&gctx, get, &venue).ok());
  EXPECT_EQ(venue.name(), "Venue mall");
  EXPECT_EQ(venue.published_version(), 0);

  grpc::ClientContext uctx;
  Authorize(&uctx);
  v1::UpdateVenueRequest update;
  update.mutable_venue()->set_id("mall");
  update.mutable_venue()->set_name("The Mall");
  ASSERT_TRUE(admin_->UpdateVenue(&uctx, update, &venue).ok());
  EXPECT_EQ(venue.name(), "The Mall");

  grpc::ClientContext dctx;
  Authorize(&dctx);
  v1::DeleteVenueRequest del;
  del.set_venue_id("mall");
  v1::DeleteVenueResponse dresp;
  ASSERT_TRUE(admin_->DeleteVenue(&dctx, del, &dresp).ok());
  grpc::ClientContext g2;
  Authorize(&g2);
  EXPECT_EQ(admin_->GetVenue(&g2, get, &venue).error_code(), grpc::NOT_FOUND);
}

TEST_F(ServerTest, FloorsAreValidatedAndPublishNeedsOne) {
  ASSERT_TRUE(CreateVenue("mall", false).ok());
  grpc::ClientContext pctx;
  Authorize(&pctx);
  v1::PublishRequest preq;
  preq.set_venue_id("mall");
  v1::MapVersion version;
  EXPECT_EQ(admin_->Publish(&pctx, preq, &version).error_code(), grpc::FAILED_PRECONDITION);
  const grpc::Status broken = PutFloor("mall", "F1", "{\"type\":\"FeatureCollection\",");
  EXPECT_EQ(broken.error_code(), grpc::INVALID_ARGUMENT);
  EXPECT_FALSE(broken.error_message().empty());
  EXPECT_EQ(PutFloor("mall", "F1", "[1,2,3]").error_code(), grpc::INVALID_ARGUMENT);
  ASSERT_TRUE(PutFloor("mall", "F1", SquareFloorGeoJson()).ok());

  grpc::ClientContext gctx;
  Authorize(&gctx);
  v1::GetFloorRequest get;
  get.set_venue_id("mall");
  get.set_floor("F1");
  v1::Floor floor;
  ASSERT_TRUE(admin_->GetFloor(&gctx, get, &floor).ok());
  EXPECT_EQ(floor.ordinal().value(), 0);
  EXPECT_EQ(floor.wall_segments(), 8);  // 4 outline walls + 4 shop walls
  EXPECT_NEAR(floor.walkable_area_m2(), 400 - 16, 8.0);

  grpc::ClientContext p2;
  Authorize(&p2);
  ASSERT_TRUE(admin_->Publish(&p2, preq, &version).ok());
  EXPECT_EQ(version.version(), 1);
  EXPECT_EQ(version.floors(), 1);
  // A broken upload after publishing leaves version 1 serving, and the draft's floor intact.
  EXPECT_EQ(PutFloor("mall", "F1", "not json").error_code(), grpc::INVALID_ARGUMENT);
  grpc::ClientContext g2;
  Authorize(&g2);
  ASSERT_TRUE(admin_->GetFloor(&g2, get, &floor).ok());
  EXPECT_EQ(floor.wall_segments(), 8);
}

TEST_F(ServerTest, TrackRefusesBadStarts) {
  ASSERT_TRUE(CreateVenue("draft-only", false).ok());
  struct Case {
    std::string name;
    v1::TrackRequest first;
    grpc::StatusCode want;
  };
  v1::TrackRequest batch;
  batch.mutable_batch()->set_seq(1);
  v1::TrackRequest no_device = Start("draft-only");
  no_device.mutable_start()->clear_device_id();
  v1::TrackRequest pdr_only = Start("draft-only");
  pdr_only.mutable_start()->mutable_options()->set_mode(v1::TRACK_MODE_PDR_ONLY);
  const std::vector<Case> cases = {
      {"batch before start", batch, grpc::FAILED_PRECONDITION},
      {"empty request", v1::TrackRequest(), grpc::FAILED_PRECONDITION},
      {"unknown venue", Start("nowhere"), grpc::NOT_FOUND},
      {"never published", Start("draft-only"), grpc::FAILED_PRECONDITION},
      {"no device id", no_device, grpc::INVALID_ARGUMENT},
      {"pdr_only without a position", pdr_only, grpc::INVALID_ARGUMENT},
  };
  for (const auto& c : cases) {
    grpc::ClientContext ctx;
    auto stream = locator_->Track(&ctx);
    stream->Write(c.first);
    v1::TrackResponse resp;
    while (stream->Read(&resp)) {
    }
    const grpc::Status st = stream->Finish();
    EXPECT_EQ(st.error_code(), c.want) << c.name << ": " << st.error_message();
    EXPECT_FALSE(st.error_message().empty()) << c.name;
  }
}

TEST_F(ServerTest, TrackStartsPinsTheVersionAndNeverFakesEstimates) {
  ASSERT_TRUE(CreateVenue("mall", true).ok());
  grpc::ClientContext ctx;
  auto stream = locator_->Track(&ctx);
  ASSERT_TRUE(stream->Write(Start("mall")));
  v1::TrackResponse resp;
  ASSERT_TRUE(stream->Read(&resp));
  ASSERT_TRUE(resp.has_started());
  EXPECT_EQ(resp.started().session_id().size(), 32u);
  EXPECT_EQ(resp.started().resume_token().size(), 32u);
  EXPECT_NE(resp.started().session_id(), resp.started().resume_token());
  EXPECT_EQ(resp.started().map_version(), 1);
  EXPECT_EQ(resp.started().mode(), v1::TRACK_MODE_FULL);

  // The venue has no floors and no survey: batches are consumed, nothing can be estimated.
  for (int seq = 1; seq <= 3; ++seq) {
    v1::TrackRequest batch;
    batch.mutable_batch()->set_seq(seq);
    for (int i = 0; i < 10; ++i) {
      auto* a = batch.mutable_batch()->add_accelerometer();
      a->set_t_us(seq * 200000 + i * 20000);
      a->set_z(9.81f);
    }
    ASSERT_TRUE(stream->Write(batch));
  }
  stream->WritesDone();
  while (stream->Read(&resp)) {
    EXPECT_FALSE(resp.has_estimate()) << "no estimate may be faked";
  }
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(ServerTest, OversizedBatchIsResourceExhausted) {
  ASSERT_TRUE(CreateVenue("mall", true).ok());
  grpc::ClientContext ctx;
  auto stream = locator_->Track(&ctx);
  ASSERT_TRUE(stream->Write(Start("mall")));
  v1::TrackResponse resp;
  ASSERT_TRUE(stream->Read(&resp));
  v1::TrackRequest batch;
  for (int i = 0; i < 5000; ++i) batch.mutable_batch()->add_gyroscope()->set_t_us(i);
  ASSERT_TRUE(stream->Write(batch));
  while (stream->Read(&resp)) {
  }
  const grpc::Status st = stream->Finish();
  EXPECT_EQ(st.error_code(), grpc::RESOURCE_EXHAUSTED);
  EXPECT_NE(st.error_message().find("gyroscope"), std::string::npos) << st.error_message();
}

TEST_F(ServerTest, SecondStartIsRefused) {
  ASSERT_TRUE(CreateVenue("mall", true).ok());
  grpc::ClientContext ctx;
  auto stream = locator_->Track(&ctx);
  ASSERT_TRUE(stream->Write(Start("mall")));
  v1::TrackResponse resp;
  ASSERT_TRUE(stream->Read(&resp));
  ASSERT_TRUE(stream->Write(Start("mall")));
  while (stream->Read(&resp)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::FAILED_PRECONDITION);
}

TEST_F(ServerTest, DeletingAPinnedVenueNeedsForceAndEndsItsSessions) {
  ASSERT_TRUE(CreateVenue("mall", true).ok());
  grpc::ClientContext tctx;
  auto stream = locator_->Track(&tctx);
  ASSERT_TRUE(stream->Write(Start("mall")));
  v1::TrackResponse resp;
  ASSERT_TRUE(stream->Read(&resp));

  v1::DeleteVenueRequest del;
  del.set_venue_id("mall");
  v1::DeleteVenueResponse dresp;
  {
    grpc::ClientContext ctx;
    Authorize(&ctx);
    EXPECT_EQ(admin_->DeleteVenue(&ctx, del, &dresp).error_code(), grpc::FAILED_PRECONDITION);
  }
  del.set_force(true);
  grpc::ClientContext ctx;
  Authorize(&ctx);
  ASSERT_TRUE(admin_->DeleteVenue(&ctx, del, &dresp).ok());
  EXPECT_EQ(dresp.ended_sessions(), 1);
  while (stream->Read(&resp)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::UNAVAILABLE);
}

TEST_F(ServerTest, ShutdownEndsOpenStreamsWithUnavailable) {
  ASSERT_TRUE(CreateVenue("mall", true).ok());
  grpc::ClientContext tctx;
  auto stream = locator_->Track(&tctx);
  ASSERT_TRUE(stream->Write(Start("mall")));
  v1::TrackResponse resp;
  ASSERT_TRUE(stream->Read(&resp));
  std::thread stopper([this] { server_->Shutdown(); });
  while (stream->Read(&resp)) {
  }
  EXPECT_EQ(stream->Finish().error_code(), grpc::UNAVAILABLE);
  stopper.join();
}

TEST_F(ServerTest, VenuesSurviveARestart) {
  ASSERT_TRUE(CreateVenue("mall", true).ok());
  server_->Shutdown();
  server_.reset();
  StartServer();
  grpc::ClientContext ctx;
  Authorize(&ctx);
  v1::ListVenuesResponse resp;
  ASSERT_TRUE(admin_->ListVenues(&ctx, {}, &resp).ok());
  ASSERT_EQ(resp.venues_size(), 1);
  EXPECT_EQ(resp.venues(0).id(), "mall");
  EXPECT_EQ(resp.venues(0).published_version(), 1);
}

}  // namespace
}  // namespace xins::server
