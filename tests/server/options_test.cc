#include "xins/server/options.h"

#include <gtest/gtest.h>

namespace xins::server {
namespace {

TEST(ServerFlagsTest, DefaultsAreTheContract) {
  auto o = ParseServerFlags({});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->db_path, "var/xins.db");
  EXPECT_EQ(o->grpc_listen, "127.0.0.1:50051");
  EXPECT_EQ(o->http_listen, "127.0.0.1:8080");
  EXPECT_EQ(o->admin_token_file, "var/admin-token");
}

TEST(ServerFlagsTest, ParsesBothSpellings) {
  auto o = ParseServerFlags({"--db", "/tmp/x.db", "--grpc-listen=0.0.0.0:0", "--http-listen",
                             "[::1]:9000", "--admin-token-file=/tmp/t", "--worker-threads", "3"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->db_path, "/tmp/x.db");
  EXPECT_EQ(o->grpc_listen, "0.0.0.0:0");
  EXPECT_EQ(o->http_listen, "[::1]:9000");
  EXPECT_EQ(o->admin_token_file, "/tmp/t");
  EXPECT_EQ(o->worker_threads, 3);
}

TEST(ServerFlagsTest, RejectsBadInputWithAReason) {
  EXPECT_EQ(ParseServerFlags({"--nope"}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--db"}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--grpc-listen", "noport"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--http-listen", "h:70000"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--worker-threads", "x"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--help"}).status().code(), absl::StatusCode::kNotFound);
  auto half_tls = ParseServerFlags({"--tls-cert", "/tmp/c.pem"});
  EXPECT_EQ(half_tls.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(half_tls.status().message().find("--tls-key"), std::string::npos);
}

// Each refusal names the flag or the value it could not take.
TEST(ServerFlagsTest, ErrorsNameTheFlag) {
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {"--nope"}, {"--db"}, {"--worker-threads", "x"}, {"--max-sessions=0"}}) {
    auto o = ParseServerFlags(args);
    ASSERT_FALSE(o.ok()) << args[0];
    const std::string flag = args[0].substr(0, args[0].find('='));
    EXPECT_NE(o.status().message().find(flag), std::string::npos) << o.status();
  }
}

TEST(ServerFlagsTest, HelpListsTheFlagsWithTheirDefaults) {
  auto help = ParseServerFlags({"--help"});
  ASSERT_EQ(help.status().code(), absl::StatusCode::kNotFound);
  const std::string text(help.status().message());
  for (const char* shown : {"--db", "var/xins.db", "--grpc-listen", "127.0.0.1:50051",
                            "--max-sessions", "10000", "--tls-key", "SIGHUP"}) {
    EXPECT_NE(text.find(shown), std::string::npos) << shown;
  }
}

TEST(ServerFlagsTest, TlsTakesACertificateAndItsKey) {
  auto o = ParseServerFlags({"--tls-cert", "/tmp/c.pem", "--tls-key=/tmp/k.pem"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_TRUE(o->tls());
  EXPECT_EQ(o->tls_key, "/tmp/k.pem");
  EXPECT_FALSE(ParseServerFlags({})->tls());
}

// --search-threads (session_queue.h): unset follows the worker threads (-1); 0 turns the lane
// off; beyond 256 or below 0 it is refused with the flag's name.
TEST(ServerFlagsTest, SearchThreads) {
  EXPECT_EQ(ParseServerFlags({})->search_threads, -1);
  auto o = ParseServerFlags({"--search-threads", "0"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->search_threads, 0);
  EXPECT_EQ(ParseServerFlags({"--search-threads=12"})->search_threads, 12);
  for (const char* bad : {"-2", "257", "x"}) {
    auto r = ParseServerFlags({"--search-threads", bad});
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(r.status().message().find("--search-threads"), std::string::npos) << bad;
  }
}

TEST(ServerFlagsTest, SessionAndMemoryLimits) {
  auto o = ParseServerFlags({"--max-sessions-per-client", "3", "--grpc-memory-mib=512"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->max_sessions_per_client, 3);
  EXPECT_EQ(o->grpc_memory_mib, 512);
  EXPECT_EQ(ParseServerFlags({})->max_sessions_per_client, 16);
  EXPECT_FALSE(ParseServerFlags({"--max-sessions-per-client", "0"}).ok());
  EXPECT_FALSE(ParseServerFlags({"--grpc-memory-mib", "1"}).ok());
}

TEST(HostPortTest, SplitsHostAndPort) {
  auto hp = ParseHostPort("[::1]:123");
  ASSERT_TRUE(hp.ok());
  EXPECT_EQ(hp->host, "::1");
  EXPECT_EQ(hp->port, 123);
  hp = ParseHostPort("localhost:0");
  ASSERT_TRUE(hp.ok());
  EXPECT_EQ(hp->host, "localhost");
  EXPECT_EQ(hp->port, 0);
  EXPECT_FALSE(ParseHostPort(":80").ok());
  EXPECT_FALSE(ParseHostPort("host:-1").ok());
}

}  // namespace
}  // namespace xins::server
