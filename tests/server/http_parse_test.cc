// ParseHttpRequest: the request a connection reads from bytes, or the 4xx it answers.
#include <gtest/gtest.h>

#include "xins/server/http_server.h"

namespace xins::server {
namespace {

const HttpServer::Limits kLimits{/*header_bytes=*/1024, /*body_bytes=*/64, /*request_timeout_s=*/30};

TEST(HttpParseTest, ARequestWithQueryHeadersAndBody) {
  auto r = ParseHttpRequest(
      "POST /v1/venues/mall/survey?source=s1 HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer t\r\n"
      "Content-Length: 5\r\n\r\nhello",
      kLimits);
  ASSERT_TRUE(std::holds_alternative<HttpRequest>(r)) << std::get<HttpResponse>(r).body;
  const auto& req = std::get<HttpRequest>(r);
  EXPECT_EQ(req.method, "POST");
  EXPECT_EQ(req.path, "/v1/venues/mall/survey");
  EXPECT_EQ(req.query, "source=s1");
  EXPECT_EQ(req.Header("authorization"), "Bearer t");
  EXPECT_EQ(req.body, "hello");
}

int StatusOf(std::string_view bytes) {
  auto r = ParseHttpRequest(bytes, kLimits);
  if (std::holds_alternative<HttpRequest>(r)) return 0;
  const auto& resp = std::get<HttpResponse>(r);
  EXPECT_NE(resp.body.find("\"error\""), std::string::npos) << resp.body;
  return resp.status;
}

TEST(HttpParseTest, BadBytesGet400AndOversizedOnes413) {
  EXPECT_EQ(StatusOf("GET / HTTP/1.1\r\n\r\n"), 0);
  EXPECT_EQ(StatusOf("NOT HTTP AT ALL\r\n\r\n"), 400);
  EXPECT_EQ(StatusOf(""), 400);
  EXPECT_EQ(StatusOf("GET / HTTP/1.1\r\nHost: x\r\n"), 400);  // the header never ends
  EXPECT_EQ(StatusOf("POST / HTTP/1.1\r\nContent-Length: 10\r\n\r\nshort"), 400);  // truncated
  EXPECT_EQ(StatusOf("GET / HTTP/1.1\r\nX: " + std::string(2000, 'a') + "\r\n\r\n"), 413);
  EXPECT_EQ(StatusOf("POST / HTTP/1.1\r\nContent-Length: 100\r\n\r\n" + std::string(100, 'b')),
            413);
}

}  // namespace
}  // namespace xins::server
