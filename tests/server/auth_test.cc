#include "xins/server/auth.h"

#include <fstream>

#include <gtest/gtest.h>

namespace xins::server {
namespace {

std::string WriteFile(const std::string& name, const std::string& content) {
  std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path, std::ios::trunc) << content;
  return path;
}

TEST(AdminAuthTest, AcceptsOnlyTheBearerToken) {
  auto auth = AdminAuth::FromFile(WriteFile("tok1", "  s3cret-token-0123456789\n"));
  ASSERT_TRUE(auth.ok()) << auth.status();
  EXPECT_TRUE((*auth)->Check("Bearer s3cret-token-0123456789").ok());
  EXPECT_TRUE((*auth)->Check("bearer s3cret-token-0123456789").ok());  // scheme is case-free
  EXPECT_EQ((*auth)->Check("Bearer s3cret-token-012345678").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Check("Bearer s3cret-token-0123456789x").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Check("s3cret-token-0123456789").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Check("Basic s3cret-token-0123456789").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ((*auth)->Check("").code(), absl::StatusCode::kUnauthenticated);
}

TEST(AdminAuthTest, MessagesNeverContainTheToken) {
  auto auth = AdminAuth::FromFile(WriteFile("tok2", "another-long-token-abcdef"));
  ASSERT_TRUE(auth.ok());
  for (const char* presented : {"", "Bearer wrong", "Bearer another-long-token-abcdeX"}) {
    auto st = (*auth)->Check(presented);
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(std::string(st.message()).find("another-long-token"), std::string::npos);
  }
}

TEST(AdminAuthTest, RefusesMissingShortOrBinaryTokenFiles) {
  auto missing = AdminAuth::FromFile(::testing::TempDir() + "/does-not-exist");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(missing.status().message().find("does-not-exist"), std::string::npos);
  EXPECT_FALSE(AdminAuth::FromFile(WriteFile("short", "abc\n")).ok());
  EXPECT_FALSE(AdminAuth::FromFile(WriteFile("spaces", "0123456789 0123456789")).ok());
}

TEST(AdminAuthTest, ReloadReplacesTheTokenAndKeepsItOnFailure) {
  const std::string path = WriteFile("tok3", "first-token-0123456789");
  auto auth = AdminAuth::FromFile(path);
  ASSERT_TRUE(auth.ok());
  WriteFile("tok3", "second-token-0123456789");
  ASSERT_TRUE((*auth)->Reload().ok());
  EXPECT_FALSE((*auth)->Check("Bearer first-token-0123456789").ok());
  EXPECT_TRUE((*auth)->Check("Bearer second-token-0123456789").ok());
  WriteFile("tok3", "x");  // too short: reload fails, the second token stays
  EXPECT_FALSE((*auth)->Reload().ok());
  EXPECT_TRUE((*auth)->Check("Bearer second-token-0123456789").ok());
}

TEST(ConstantTimeEqualsTest, ComparesWholeStrings) {
  EXPECT_TRUE(ConstantTimeEquals("", ""));
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "ab"));
  EXPECT_FALSE(ConstantTimeEquals(std::string("a\0b", 3), std::string("a\0c", 3)));
}

}  // namespace
}  // namespace xins::server
