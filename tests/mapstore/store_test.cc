// Tests of xins::mapstore::Store on real SQLite files in a fresh temporary
// directory per test.
#include "xins/mapstore/store.h"

#include <sqlite3.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace xins::mapstore {
namespace {

using ::testing::HasSubstr;

bool FileExists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in),
                     std::istreambuf_iterator<char>());
}

void WriteFile(const std::string& path, const std::string& contents) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << contents;
  ASSERT_TRUE(out.good()) << path;
}

// A raw sqlite3 connection, independent of the Store, to build and inspect
// files.
class RawDb {
 public:
  explicit RawDb(const std::string& path) {
    int rc =
        sqlite3_open_v2(path.c_str(), &db_,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
    EXPECT_EQ(rc, SQLITE_OK) << path;
  }
  ~RawDb() { sqlite3_close(db_); }

  // Returns the sqlite result code; the test asserts on it.
  int Exec(const std::string& sql) {
    char* error = nullptr;
    int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &error);
    if (error != nullptr) {
      last_error_ = error;
      sqlite3_free(error);
    }
    return rc;
  }

  // The first column of the first row as text, or "<no row>" / "<error: ...>".
  std::string QueryText(const std::string& sql) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &stmt, nullptr) != SQLITE_OK) {
      return absl::StrCat("<error: ", sqlite3_errmsg(db_), ">");
    }
    std::string result;
    int rc = sqlite3_step(stmt);
    if (rc == SQLITE_ROW) {
      const unsigned char* text = sqlite3_column_text(stmt, 0);
      result = text != nullptr ? reinterpret_cast<const char*>(text) : "NULL";
    } else if (rc == SQLITE_DONE) {
      result = "<no row>";
    } else {
      result = absl::StrCat("<error: ", sqlite3_errmsg(db_), ">");
    }
    sqlite3_finalize(stmt);
    return result;
  }

  const std::string& last_error() const { return last_error_; }

 private:
  sqlite3* db_ = nullptr;
  std::string last_error_;
};

// The exact v1 schema (DESIGN: Schema v1), written by hand.
constexpr char kV1Schema[] =
    "CREATE TABLE meta(key LONGVARCHAR NOT NULL UNIQUE PRIMARY KEY,"
    "                  value LONGVARCHAR);"
    "CREATE TABLE venues(id TEXT PRIMARY KEY, name TEXT NOT NULL,"
    "                    description TEXT NOT NULL DEFAULT '',"
    "                    created_unix_ms INTEGER NOT NULL,"
    "                    updated_unix_ms INTEGER NOT NULL);";

class StoreTestBase : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = ::testing::TempDir();
    if (pattern.empty() || pattern.back() != '/') pattern += '/';
    pattern += "xins_store_test_XXXXXX";
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    ASSERT_NE(mkdtemp(buffer.data()), nullptr) << pattern;
    dir_ = buffer.data();
    path_ = dir_ + "/xins.db";
  }

  void TearDown() override {
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
      std::remove((path_ + suffix).c_str());
    }
    rmdir(dir_.c_str());
  }

  StoreOptions FakeClockOptions() {
    StoreOptions options;
    options.now_unix_ms = [this] { return now_ms_.load(); };
    return options;
  }

  std::unique_ptr<Store> OpenOrDie(const std::string& path,
                                   const StoreOptions& options) {
    absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path, options);
    EXPECT_TRUE(store.ok()) << store.status();
    return store.ok() ? std::move(*store) : nullptr;
  }

  static Venue MakeVenue(std::string id, std::string name = "Name",
                         std::string description = "") {
    Venue venue;
    venue.id = std::move(id);
    venue.name = std::move(name);
    venue.description = std::move(description);
    return venue;
  }

  std::string dir_;
  std::string path_;
  std::atomic<int64_t> now_ms_{1700000000000};
};

class StoreTest : public StoreTestBase {
 protected:
  void SetUp() override {
    StoreTestBase::SetUp();
    store_ = OpenOrDie(path_, FakeClockOptions());
    ASSERT_NE(store_, nullptr);
  }
  void TearDown() override {
    store_.reset();
    StoreTestBase::TearDown();
  }

  std::unique_ptr<Store> store_;
};

TEST_F(StoreTest, NewFileIsAtCurrentSchemaVersion) {
  EXPECT_EQ(store_->schema_version(), Store::kCurrentSchemaVersion);
  EXPECT_EQ(store_->path(), path_);
  EXPECT_TRUE(FileExists(path_));
  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT value FROM meta WHERE key = 'version'"),
            std::to_string(Store::kCurrentSchemaVersion));
  EXPECT_EQ(raw.QueryText(
                "SELECT value FROM meta WHERE key = 'last_compatible_version'"),
            std::to_string(Store::kCompatibleSchemaVersion));
}

TEST_F(StoreTest, CreateAndGetVenue) {
  now_ms_ = 1234;
  Venue input = MakeVenue("mall-1", "Big Mall", "Three floors");
  input.created_unix_ms = 99;  // All three are ignored on input.
  input.updated_unix_ms = 98;
  input.published_version = 7;
  absl::StatusOr<Venue> created = store_->CreateVenue(input);
  ASSERT_TRUE(created.ok()) << created.status();
  EXPECT_EQ(created->id, "mall-1");
  EXPECT_EQ(created->name, "Big Mall");
  EXPECT_EQ(created->description, "Three floors");
  EXPECT_EQ(created->created_unix_ms, 1234);
  EXPECT_EQ(created->updated_unix_ms, 1234);
  EXPECT_EQ(created->published_version, 0);

  absl::StatusOr<Venue> got = store_->GetVenue("mall-1");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->id, "mall-1");
  EXPECT_EQ(got->name, "Big Mall");
  EXPECT_EQ(got->description, "Three floors");
  EXPECT_EQ(got->created_unix_ms, 1234);
  EXPECT_EQ(got->updated_unix_ms, 1234);
  EXPECT_EQ(got->published_version, 0);
}

TEST_F(StoreTest, UsesWallClockByDefault) {
  std::unique_ptr<Store> store = OpenOrDie(":memory:", StoreOptions());
  ASSERT_NE(store, nullptr);
  int64_t before = std::chrono::duration_cast<std::chrono::milliseconds>(
                       std::chrono::system_clock::now().time_since_epoch())
                       .count();
  absl::StatusOr<Venue> created = store->CreateVenue(MakeVenue("a"));
  int64_t after = std::chrono::duration_cast<std::chrono::milliseconds>(
                      std::chrono::system_clock::now().time_since_epoch())
                      .count();
  ASSERT_TRUE(created.ok()) << created.status();
  EXPECT_GE(created->created_unix_ms, before);
  EXPECT_LE(created->created_unix_ms, after);
}

TEST_F(StoreTest, DuplicateIdIsAlreadyExists) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("dup", "first")).ok());
  absl::StatusOr<Venue> again = store_->CreateVenue(MakeVenue("dup", "second"));
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists)
      << again.status();
  EXPECT_THAT(std::string(again.status().message()), HasSubstr("'dup'"));
  // The first venue is untouched.
  absl::StatusOr<Venue> got = store_->GetVenue("dup");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->name, "first");
}

TEST_F(StoreTest, UnknownVenueIsNotFound) {
  EXPECT_EQ(store_->GetVenue("nope").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->UpdateVenue(MakeVenue("nope")).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteVenue("nope").code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->Publish("nope", "", {}).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->ListVersions("nope").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(store_->GetVenue("nope").status().message()),
              HasSubstr("nope"));
}

TEST_F(StoreTest, InvalidIdsAreRejected) {
  const std::string bad_ids[] = {
      "",           "Mall", "MALL",          std::string(64, 'a'),
      "a/b",        "..",   "../etc/passwd", "-lead",
      "_lead",      "a b",  "a.b",           std::string("a\0b", 3),
      "caf\xc3\xa9"};
  for (const std::string& id : bad_ids) {
    SCOPED_TRACE(absl::CHexEscape(id));
    absl::StatusOr<Venue> created = store_->CreateVenue(MakeVenue(id));
    EXPECT_EQ(created.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(created.status().message()),
                HasSubstr("[a-z0-9][a-z0-9_-]{0,62}"));
    EXPECT_EQ(store_->GetVenue(id).status().code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(store_->UpdateVenue(MakeVenue(id)).status().code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(store_->DeleteVenue(id).code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(store_->Publish(id, "", {}).status().code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(store_->ListVersions(id).status().code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(ValidateVenueId(id).code(), absl::StatusCode::kInvalidArgument);
  }
  absl::StatusOr<VenuePage> page = store_->ListVenues(0, "");
  ASSERT_TRUE(page.ok()) << page.status();
  EXPECT_TRUE(page->venues.empty());
}

TEST_F(StoreTest, BoundaryIdsAreAccepted) {
  const std::string good_ids[] = {"a", "0", "a-b_c", "9lives",
                                  std::string(63, 'z')};
  for (const std::string& id : good_ids) {
    SCOPED_TRACE(id);
    EXPECT_TRUE(ValidateVenueId(id).ok());
    absl::StatusOr<Venue> created = store_->CreateVenue(MakeVenue(id));
    EXPECT_TRUE(created.ok()) << created.status();
    EXPECT_TRUE(store_->GetVenue(id).ok());
  }
}

TEST_F(StoreTest, NameAndDescriptionLimits) {
  EXPECT_TRUE(
      store_->CreateVenue(MakeVenue("n200", std::string(200, 'x'))).ok());
  absl::StatusOr<Venue> long_name =
      store_->CreateVenue(MakeVenue("n201", std::string(201, 'x')));
  EXPECT_EQ(long_name.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(long_name.status().message()), HasSubstr("200"));

  EXPECT_TRUE(
      store_->CreateVenue(MakeVenue("d4000", "n", std::string(4000, 'y')))
          .ok());
  absl::StatusOr<Venue> long_description =
      store_->CreateVenue(MakeVenue("d4001", "n", std::string(4001, 'y')));
  EXPECT_EQ(long_description.status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(long_description.status().message()),
              HasSubstr("4000"));

  // UTF-8 is fine; broken UTF-8 and NUL bytes are not.
  absl::StatusOr<Venue> utf8 =
      store_->CreateVenue(MakeVenue("utf8", "Caf\xc3\xa9 \xe2\x82\xac"));
  ASSERT_TRUE(utf8.ok()) << utf8.status();
  EXPECT_EQ(store_->GetVenue("utf8")->name, "Caf\xc3\xa9 \xe2\x82\xac");
  EXPECT_EQ(store_->CreateVenue(MakeVenue("bad1", "\xc3")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->CreateVenue(MakeVenue("bad2", "\xff\xfe")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->CreateVenue(MakeVenue("bad3", std::string("a\0b", 3)))
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->UpdateVenue(MakeVenue("utf8", std::string(201, 'x')))
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->Publish("utf8", std::string(4001, 'n'), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->GetVenue("bad1").status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(StoreTest, ListVenuesPaginatesInIdOrder) {
  std::vector<std::string> ids;
  for (int i = 0; i < 25; ++i) ids.push_back(absl::StrCat("venue-", i));
  std::vector<std::string> shuffled = ids;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937(42));
  for (const std::string& id : shuffled) {
    ASSERT_TRUE(store_->CreateVenue(MakeVenue(id, "name of " + id)).ok());
  }
  std::sort(ids.begin(), ids.end());

  std::vector<std::string> listed;
  std::vector<size_t> page_sizes;
  std::string token;
  std::set<std::string> tokens;
  do {
    absl::StatusOr<VenuePage> page = store_->ListVenues(7, token);
    ASSERT_TRUE(page.ok()) << page.status();
    page_sizes.push_back(page->venues.size());
    for (const Venue& venue : page->venues) {
      listed.push_back(venue.id);
      EXPECT_EQ(venue.name, "name of " + venue.id);
    }
    token = page->next_page_token;
    if (!token.empty()) {
      EXPECT_TRUE(tokens.insert(token).second) << token;
    }
    ASSERT_LE(page_sizes.size(), 10u) << "pagination does not terminate";
  } while (!token.empty());
  EXPECT_EQ(page_sizes, (std::vector<size_t>{7, 7, 7, 4}));
  EXPECT_EQ(listed, ids);

  // Exactly one full page has no next token.
  absl::StatusOr<VenuePage> all = store_->ListVenues(25, "");
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->venues.size(), 25u);
  EXPECT_TRUE(all->next_page_token.empty());
}

TEST_F(StoreTest, ListVenuesTokenSurvivesDeletionOfLastListedVenue) {
  for (const char* id : {"a", "b", "c", "d"}) {
    ASSERT_TRUE(store_->CreateVenue(MakeVenue(id)).ok());
  }
  absl::StatusOr<VenuePage> first = store_->ListVenues(2, "");
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_EQ(first->venues.size(), 2u);
  ASSERT_TRUE(store_->DeleteVenue("b").ok());
  absl::StatusOr<VenuePage> second =
      store_->ListVenues(2, first->next_page_token);
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_EQ(second->venues.size(), 2u);
  EXPECT_EQ(second->venues[0].id, "c");
  EXPECT_EQ(second->venues[1].id, "d");
  EXPECT_TRUE(second->next_page_token.empty());
}

TEST_F(StoreTest, ListVenuesDefaultPageSize) {
  for (int i = 0; i < Store::kDefaultPageSize + 1; ++i) {
    ASSERT_TRUE(store_->CreateVenue(MakeVenue(absl::StrCat("v", i))).ok());
  }
  for (int page_size : {0, -5}) {
    absl::StatusOr<VenuePage> page = store_->ListVenues(page_size, "");
    ASSERT_TRUE(page.ok()) << page.status();
    EXPECT_EQ(page->venues.size(), size_t{Store::kDefaultPageSize});
    EXPECT_FALSE(page->next_page_token.empty());
    absl::StatusOr<VenuePage> rest =
        store_->ListVenues(page_size, page->next_page_token);
    ASSERT_TRUE(rest.ok()) << rest.status();
    EXPECT_EQ(rest->venues.size(), 1u);
    EXPECT_TRUE(rest->next_page_token.empty());
  }
}

TEST_F(StoreTest, ListVenuesPageSizeIsCapped) {
  // In memory: 1001 autocommit inserts on a file would fsync 1001 times.
  std::unique_ptr<Store> store = OpenOrDie(":memory:", StoreOptions());
  ASSERT_NE(store, nullptr);
  for (int i = 0; i < Store::kMaxPageSize + 1; ++i) {
    ASSERT_TRUE(store->CreateVenue(MakeVenue(absl::StrCat("v", i))).ok());
  }
  absl::StatusOr<VenuePage> page = store->ListVenues(5000, "");
  ASSERT_TRUE(page.ok()) << page.status();
  EXPECT_EQ(page->venues.size(), size_t{Store::kMaxPageSize});
  EXPECT_FALSE(page->next_page_token.empty());
}

TEST_F(StoreTest, BadPageTokenIsInvalidArgument) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("a")).ok());
  const std::string bad_tokens[] = {
      "garbage!!",
      "a",  // a venue id is not a token
      absl::WebSafeBase64Escape("something else"),
      absl::WebSafeBase64Escape("venues-after:UPPER"),
      absl::WebSafeBase64Escape("venues-after:"),
  };
  for (const std::string& token : bad_tokens) {
    SCOPED_TRACE(token);
    absl::StatusOr<VenuePage> page = store_->ListVenues(10, token);
    EXPECT_EQ(page.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(page.status().message()), HasSubstr("page_token"));
  }
}

TEST_F(StoreTest, UpdateVenueChangesNameAndDescription) {
  now_ms_ = 1000;
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v", "old", "old text")).ok());
  ASSERT_TRUE(store_->Publish("v", "first", {}).ok());
  now_ms_ = 5000;
  Venue update = MakeVenue("v", "new", "new text");
  update.created_unix_ms = 1;     // ignored
  update.published_version = 42;  // ignored
  absl::StatusOr<Venue> updated = store_->UpdateVenue(update);
  ASSERT_TRUE(updated.ok()) << updated.status();
  EXPECT_EQ(updated->name, "new");
  EXPECT_EQ(updated->description, "new text");
  EXPECT_EQ(updated->created_unix_ms, 1000);
  EXPECT_EQ(updated->updated_unix_ms, 5000);
  EXPECT_EQ(updated->published_version, 1);

  absl::StatusOr<Venue> got = store_->GetVenue("v");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->name, "new");
  EXPECT_EQ(got->description, "new text");
  EXPECT_EQ(got->created_unix_ms, 1000);
  EXPECT_EQ(got->updated_unix_ms, 5000);
  EXPECT_EQ(got->published_version, 1);

  // A clock that goes backwards never makes updated < created.
  now_ms_ = 10;
  absl::StatusOr<Venue> back = store_->UpdateVenue(MakeVenue("v", "again"));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->updated_unix_ms, 1000);
}

TEST_F(StoreTest, DeleteVenue) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("keep")).ok());
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("gone")).ok());
  EXPECT_TRUE(store_->DeleteVenue("gone").ok());
  EXPECT_EQ(store_->GetVenue("gone").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteVenue("gone").code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(store_->GetVenue("keep").ok());
  absl::StatusOr<VenuePage> page = store_->ListVenues(0, "");
  ASSERT_TRUE(page.ok()) << page.status();
  ASSERT_EQ(page->venues.size(), 1u);
  EXPECT_EQ(page->venues[0].id, "keep");
}

TEST_F(StoreTest, PublishNumbersVersionsFromOne) {
  now_ms_ = 500;
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v")).ok());
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("other")).ok());
  absl::StatusOr<std::vector<MapVersion>> none = store_->ListVersions("v");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->empty());

  for (int i = 1; i <= 3; ++i) {
    now_ms_ = 1000 * i;
    absl::StatusOr<MapVersion> published =
        store_->Publish("v", absl::StrCat("note ", i), {});
    ASSERT_TRUE(published.ok()) << published.status();
    EXPECT_EQ(published->venue_id, "v");
    EXPECT_EQ(published->version, i);
    EXPECT_EQ(published->created_unix_ms, 1000 * i);
    EXPECT_EQ(published->note, absl::StrCat("note ", i));
    absl::StatusOr<Venue> venue = store_->GetVenue("v");
    ASSERT_TRUE(venue.ok()) << venue.status();
    EXPECT_EQ(venue->published_version, i);
    EXPECT_EQ(venue->updated_unix_ms, 1000 * i);
  }
  // Versions are per venue.
  absl::StatusOr<MapVersion> other = store_->Publish("other", "", {});
  ASSERT_TRUE(other.ok()) << other.status();
  EXPECT_EQ(other->version, 1);

  absl::StatusOr<std::vector<MapVersion>> versions = store_->ListVersions("v");
  ASSERT_TRUE(versions.ok()) << versions.status();
  ASSERT_EQ(versions->size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ((*versions)[i].venue_id, "v");
    EXPECT_EQ((*versions)[i].version, i + 1);
    EXPECT_EQ((*versions)[i].created_unix_ms, 1000 * (i + 1));
    EXPECT_EQ((*versions)[i].note, absl::StrCat("note ", i + 1));
  }
}

TEST_F(StoreTest, DeleteCascadesToVersions) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v")).ok());
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("w")).ok());
  ASSERT_TRUE(store_->Publish("v", "a", {}).ok());
  ASSERT_TRUE(store_->Publish("v", "b", {}).ok());
  ASSERT_TRUE(store_->Publish("w", "c", {}).ok());
  {
    RawDb raw(path_);
    ASSERT_EQ(raw.QueryText("SELECT count(*) FROM map_versions"), "3");
  }
  ASSERT_TRUE(store_->DeleteVenue("v").ok());
  {
    // The rows are really gone from the file (ON DELETE CASCADE with
    // foreign_keys=ON), not just hidden by the store.
    RawDb raw(path_);
    EXPECT_EQ(
        raw.QueryText("SELECT count(*) FROM map_versions WHERE venue_id = 'v'"),
        "0");
    EXPECT_EQ(
        raw.QueryText("SELECT count(*) FROM map_versions WHERE venue_id = 'w'"),
        "1");
  }
  // A venue re-created under the same id starts from version 1 again.
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v")).ok());
  absl::StatusOr<std::vector<MapVersion>> versions = store_->ListVersions("v");
  ASSERT_TRUE(versions.ok()) << versions.status();
  EXPECT_TRUE(versions->empty());
  absl::StatusOr<MapVersion> published = store_->Publish("v", "", {});
  ASSERT_TRUE(published.ok()) << published.status();
  EXPECT_EQ(published->version, 1);
}

TEST_F(StoreTest, DataSurvivesReopen) {
  now_ms_ = 777;
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v", "Name", "Desc")).ok());
  ASSERT_TRUE(store_->Publish("v", "first", {}).ok());
  ASSERT_TRUE(store_->Publish("v", "second", {}).ok());
  store_.reset();
  EXPECT_FALSE(FileExists(path_ + "-wal"))
      << "closing the last connection checkpoints and removes the WAL";

  store_ = OpenOrDie(path_, FakeClockOptions());
  ASSERT_NE(store_, nullptr);
  absl::StatusOr<Venue> venue = store_->GetVenue("v");
  ASSERT_TRUE(venue.ok()) << venue.status();
  EXPECT_EQ(venue->name, "Name");
  EXPECT_EQ(venue->description, "Desc");
  EXPECT_EQ(venue->created_unix_ms, 777);
  EXPECT_EQ(venue->published_version, 2);
  absl::StatusOr<std::vector<MapVersion>> versions = store_->ListVersions("v");
  ASSERT_TRUE(versions.ok()) << versions.status();
  ASSERT_EQ(versions->size(), 2u);
  EXPECT_EQ((*versions)[1].note, "second");
  absl::StatusOr<MapVersion> third = store_->Publish("v", "third", {});
  ASSERT_TRUE(third.ok()) << third.status();
  EXPECT_EQ(third->version, 3);
}

TEST_F(StoreTest, ConnectionUsesWalAndForeignKeys) {
  absl::StatusOr<ConnectionInfo> info = store_->GetConnectionInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->journal_mode, "wal");
  EXPECT_TRUE(info->foreign_keys);
  EXPECT_EQ(info->busy_timeout_ms, StoreOptions().busy_timeout_ms);

  // WAL mode is persistent in the file: a second, independent connection sees
  // it, and the -wal file exists while the store is open.
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v")).ok());
  EXPECT_TRUE(FileExists(path_ + "-wal"));
  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("PRAGMA journal_mode"), "wal");
}

TEST_F(StoreTest, BusyTimeoutWaitsThenFailsWithUnavailable) {
  StoreOptions options = FakeClockOptions();
  options.busy_timeout_ms = 300;
  store_.reset();
  store_ = OpenOrDie(path_, options);
  ASSERT_NE(store_, nullptr);
  absl::StatusOr<ConnectionInfo> info = store_->GetConnectionInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->busy_timeout_ms, 300);

  RawDb other(path_);
  ASSERT_EQ(other.Exec("BEGIN IMMEDIATE"), SQLITE_OK) << other.last_error();
  auto start = std::chrono::steady_clock::now();
  absl::StatusOr<Venue> blocked = store_->CreateVenue(MakeVenue("v"));
  auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_EQ(blocked.status().code(), absl::StatusCode::kUnavailable)
      << blocked.status();
  EXPECT_GE(waited, std::chrono::milliseconds(250));
  EXPECT_LT(waited, std::chrono::seconds(5));
  // Reads still work under WAL while the other connection holds the write lock.
  EXPECT_TRUE(store_->ListVenues(0, "").ok());

  ASSERT_EQ(other.Exec("ROLLBACK"), SQLITE_OK) << other.last_error();
  EXPECT_TRUE(store_->CreateVenue(MakeVenue("v")).ok());
}

TEST_F(StoreTest, ConcurrentUseFromSeveralThreads) {
  constexpr int kThreads = 4;
  constexpr int kPerThread = 10;
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        std::string id = absl::StrCat("t", t, "-", i);
        if (!store_->CreateVenue(MakeVenue(id)).ok()) ++failures;
        if (!store_->Publish(id, "", {}).ok()) ++failures;
        if (!store_->ListVenues(5, "").ok()) ++failures;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(failures.load(), 0);
  absl::StatusOr<VenuePage> page = store_->ListVenues(1000, "");
  ASSERT_TRUE(page.ok()) << page.status();
  EXPECT_EQ(page->venues.size(), size_t{kThreads * kPerThread});
  for (const Venue& venue : page->venues) {
    EXPECT_EQ(venue.published_version, 1) << venue.id;
  }
}

TEST_F(StoreTest, ConcurrentPublishesGetDistinctVersions) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("v")).ok());
  constexpr int kThreads = 4;
  constexpr int kPerThread = 5;
  std::vector<std::vector<int64_t>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        absl::StatusOr<MapVersion> version = store_->Publish("v", "", {});
        got[t].push_back(version.ok() ? version->version : -1);
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  std::set<int64_t> all;
  for (const auto& versions : got) all.insert(versions.begin(), versions.end());
  EXPECT_EQ(all.size(), size_t{kThreads * kPerThread});
  EXPECT_EQ(*all.begin(), 1);
  EXPECT_EQ(*all.rbegin(), kThreads * kPerThread);
}

TEST(StoreOptionsTest, IsValid) {
  StoreOptions options;
  std::string why;
  EXPECT_TRUE(options.IsValid(&why)) << why;
  options.busy_timeout_ms = -1;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("busy_timeout_ms"));
  EXPECT_FALSE(options.IsValid(nullptr));
  absl::StatusOr<std::unique_ptr<Store>> store =
      Store::Open(":memory:", options);
  EXPECT_EQ(store.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("busy_timeout_ms"));
}

class StoreOpenTest : public StoreTestBase {};

TEST_F(StoreOpenTest, MissingDirectoryIsAClearError) {
  std::string missing_dir = dir_ + "/no-such-dir";
  std::string path = missing_dir + "/xins.db";
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path);
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(store.status().message()), HasSubstr(path));
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("does not exist"));
  EXPECT_FALSE(FileExists(missing_dir)) << "the store must not create it";
}

TEST_F(StoreOpenTest, DirectoryAsPathIsAClearError) {
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(dir_);
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("directory"));
  EXPECT_EQ(Store::Open("").status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(StoreOpenTest, EmptyFileBecomesANewStore) {
  WriteFile(path_, "");
  std::unique_ptr<Store> store = OpenOrDie(path_, StoreOptions());
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->schema_version(), Store::kCurrentSchemaVersion);
}

TEST_F(StoreOpenTest, GarbageFileIsRefused) {
  std::string garbage;
  for (int i = 0; i < 8192; ++i)
    garbage += static_cast<char>("not a db!"[i % 9]);
  WriteFile(path_, garbage);
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kDataLoss)
      << store.status();
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("corrupt"));
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("not a database"));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr(path_));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("backup"));
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("move it aside"));
  EXPECT_EQ(ReadFile(path_), garbage) << "a refused file must be untouched";
}

TEST_F(StoreOpenTest, CorruptPageIsFoundByQuickCheck) {
  {
    std::unique_ptr<Store> store = OpenOrDie(path_, StoreOptions());
    ASSERT_NE(store, nullptr);
    for (int i = 0; i < 200; ++i) {
      ASSERT_TRUE(store
                      ->CreateVenue(MakeVenue(absl::StrCat("venue-", i), "n",
                                              std::string(500, 'd')))
                      .ok());
    }
  }
  // Intact, the file opens: what follows is caused by the corruption alone.
  ASSERT_NE(OpenOrDie(path_, StoreOptions()), nullptr);

  int64_t page_size = 0;
  int64_t root_page = 0;
  {
    RawDb raw(path_);
    page_size = std::stoll(raw.QueryText("PRAGMA page_size"));
    root_page = std::stoll(raw.QueryText(
        "SELECT rootpage FROM sqlite_schema WHERE name = 'venues'"));
    ASSERT_EQ(raw.QueryText("PRAGMA quick_check"), "ok");
  }
  ASSERT_FALSE(FileExists(path_ + "-wal"))
      << "pages must not be served from a WAL copy";
  ASSERT_GT(root_page, 1) << "page 1 holds the schema";
  std::string bytes = ReadFile(path_);
  ASSERT_GE(static_cast<int64_t>(bytes.size()), root_page * page_size);
  // Overwrite the venues table's root b-tree page (leaving page 1, the schema,
  // intact so that only a structural check can notice).
  for (int64_t i = 0; i < page_size; ++i) {
    bytes[(root_page - 1) * page_size + i] = static_cast<char>(0xA5 ^ (i & 7));
  }
  WriteFile(path_, bytes);

  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kDataLoss)
      << store.status();
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("quick_check found"));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("corrupt"));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr(path_));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("backup"));
}

TEST_F(StoreOpenTest, ForeignSqliteDatabaseIsRefused) {
  {
    RawDb raw(path_);
    ASSERT_EQ(raw.Exec("CREATE TABLE songs(title TEXT)"), SQLITE_OK);
  }
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_);
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("not a xins map store"));
  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT count(*) FROM sqlite_schema"), "1");
}

class StoreMigrationTest : public StoreTestBase {
 protected:
  // A file exactly as schema v1 code would have left it.
  void WriteV1File() {
    RawDb raw(path_);
    ASSERT_EQ(raw.Exec(kV1Schema), SQLITE_OK) << raw.last_error();
    ASSERT_EQ(raw.Exec("INSERT INTO meta VALUES ('version', 1), "
                       "('last_compatible_version', 1);"
                       "INSERT INTO venues VALUES "
                       "('old-mall', 'Old Mall', 'from v1', 111, 222);"),
              SQLITE_OK)
        << raw.last_error();
  }

  void WriteFileWithVersions(int version, int compatible_version) {
    {
      std::unique_ptr<Store> store = OpenOrDie(path_, StoreOptions());
      ASSERT_NE(store, nullptr);
      ASSERT_TRUE(store->CreateVenue(MakeVenue("v")).ok());
    }
    RawDb raw(path_);
    ASSERT_EQ(raw.Exec(absl::StrCat("UPDATE meta SET value = ", version,
                                    " WHERE key = 'version';"
                                    "UPDATE meta SET value = ",
                                    compatible_version,
                                    " WHERE key = 'last_compatible_version';")),
              SQLITE_OK)
        << raw.last_error();
  }
};

TEST_F(StoreMigrationTest, UpgradesV1File) {
  WriteV1File();
  std::unique_ptr<Store> store = OpenOrDie(path_, FakeClockOptions());
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->schema_version(), Store::kCurrentSchemaVersion);

  absl::StatusOr<Venue> venue = store->GetVenue("old-mall");
  ASSERT_TRUE(venue.ok()) << venue.status();
  EXPECT_EQ(venue->name, "Old Mall");
  EXPECT_EQ(venue->description, "from v1");
  EXPECT_EQ(venue->created_unix_ms, 111);
  EXPECT_EQ(venue->updated_unix_ms, 222);
  EXPECT_EQ(venue->published_version, 0);

  absl::StatusOr<MapVersion> published =
      store->Publish("old-mall", "first", {});
  ASSERT_TRUE(published.ok()) << published.status();
  EXPECT_EQ(published->version, 1);
  EXPECT_EQ(store->GetVenue("old-mall")->published_version, 1);

  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT value FROM meta WHERE key = 'version'"),
            std::to_string(Store::kCurrentSchemaVersion));
  EXPECT_EQ(raw.QueryText(
                "SELECT value FROM meta WHERE key = 'last_compatible_version'"),
            "2");
  // The upgraded file has foreign keys that cascade.
  EXPECT_THAT(raw.QueryText("SELECT sql FROM sqlite_schema WHERE name = "
                            "'map_versions'"),
              HasSubstr("ON DELETE CASCADE"));
}

TEST_F(StoreMigrationTest, UpgradedFileReopensWithoutMigrating) {
  WriteV1File();
  ASSERT_NE(OpenOrDie(path_, StoreOptions()), nullptr);
  std::unique_ptr<Store> store = OpenOrDie(path_, StoreOptions());
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->schema_version(), Store::kCurrentSchemaVersion);
  EXPECT_TRUE(store->GetVenue("old-mall").ok());
}

TEST_F(StoreMigrationTest, FailedStepRollsBackCompletely) {
  WriteV1File();
  {
    // A stray table makes the v2 step's CREATE TABLE map_versions fail after
    // its ALTER TABLE venues has already run.
    RawDb raw(path_);
    ASSERT_EQ(raw.Exec("CREATE TABLE map_versions(x)"), SQLITE_OK);
  }
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_);
  ASSERT_FALSE(store.ok());
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("from schema 1 to 2"));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("rolled back"));

  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT value FROM meta WHERE key = 'version'"), "1");
  EXPECT_EQ(raw.QueryText("SELECT count(*) FROM pragma_table_info('venues') "
                          "WHERE name = 'published_version'"),
            "0")
      << "the ALTER TABLE of the failed step must be rolled back";
  EXPECT_EQ(raw.QueryText("SELECT name FROM venues"), "Old Mall");
}

TEST_F(StoreMigrationTest, NewerIncompatibleFileIsRefused) {
  WriteFileWithVersions(Store::kCurrentSchemaVersion + 1,
                        Store::kCurrentSchemaVersion + 1);
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kFailedPrecondition)
      << store.status();
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("written by a newer xins"));
  EXPECT_THAT(std::string(store.status().message()),
              HasSubstr("upgrade xinsd"));
  EXPECT_THAT(std::string(store.status().message()), HasSubstr(path_));
  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT value FROM meta WHERE key = 'version'"),
            std::to_string(Store::kCurrentSchemaVersion + 1));
}

TEST_F(StoreMigrationTest, NewerCompatibleFileOpensUnchanged) {
  WriteFileWithVersions(Store::kCurrentSchemaVersion + 1, Store::kCurrentSchemaVersion);
  std::unique_ptr<Store> store = OpenOrDie(path_, StoreOptions());
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->schema_version(), Store::kCurrentSchemaVersion + 1);
  EXPECT_TRUE(store->GetVenue("v").ok());
  EXPECT_TRUE(store->Publish("v", "", {}).ok());
  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT value FROM meta WHERE key = 'version'"),
            std::to_string(Store::kCurrentSchemaVersion + 1))
      << "a newer file is never downgraded";
}

// The exact v2 schema (v1 plus migration 2), written by hand.
constexpr char kV2Additions[] =
    "ALTER TABLE venues ADD COLUMN published_version INTEGER NOT NULL "
    "DEFAULT 0;"
    "CREATE TABLE map_versions("
    "    venue_id TEXT NOT NULL REFERENCES venues(id) ON DELETE CASCADE,"
    "    version INTEGER NOT NULL, created_unix_ms INTEGER NOT NULL,"
    "    note TEXT NOT NULL DEFAULT '', PRIMARY KEY(venue_id, version));";

TEST_F(StoreMigrationTest, UpgradesV2FileKeepingItsData) {
  {
    RawDb raw(path_);
    ASSERT_EQ(raw.Exec(kV1Schema), SQLITE_OK) << raw.last_error();
    ASSERT_EQ(raw.Exec(kV2Additions), SQLITE_OK) << raw.last_error();
    ASSERT_EQ(raw.Exec("INSERT INTO meta VALUES ('version', 2), "
                       "('last_compatible_version', 2);"
                       "INSERT INTO venues VALUES "
                       "('old-mall', 'Old Mall', 'from v2', 111, 333, 2);"
                       "INSERT INTO map_versions VALUES "
                       "('old-mall', 1, 200, 'first'), "
                       "('old-mall', 2, 300, 'second');"),
              SQLITE_OK)
        << raw.last_error();
  }
  std::unique_ptr<Store> store = OpenOrDie(path_, FakeClockOptions());
  ASSERT_NE(store, nullptr);
  EXPECT_EQ(store->schema_version(), Store::kCurrentSchemaVersion);

  absl::StatusOr<Venue> venue = store->GetVenue("old-mall");
  ASSERT_TRUE(venue.ok()) << venue.status();
  EXPECT_EQ(venue->name, "Old Mall");
  EXPECT_EQ(venue->description, "from v2");
  EXPECT_EQ(venue->created_unix_ms, 111);
  EXPECT_EQ(venue->updated_unix_ms, 333);
  EXPECT_EQ(venue->published_version, 2);

  absl::StatusOr<std::vector<MapVersion>> versions =
      store->ListVersions("old-mall");
  ASSERT_TRUE(versions.ok()) << versions.status();
  ASSERT_EQ(versions->size(), 2u);
  EXPECT_EQ((*versions)[0].note, "first");
  EXPECT_EQ((*versions)[0].created_unix_ms, 200);
  EXPECT_EQ((*versions)[1].version, 2);
  EXPECT_EQ((*versions)[1].note, "second");
  EXPECT_EQ((*versions)[1].floors, 0);
  EXPECT_EQ((*versions)[1].fingerprints, 0);

  // A v2 version has no content; it loads as an empty version.
  absl::StatusOr<MapContent> loaded = store->LoadVersion("old-mall", 2);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_TRUE(loaded->floors.empty());
  EXPECT_TRUE(loaded->models.empty());

  // The new tables work on the upgraded file.
  FloorRecord floor;
  floor.venue_id = "old-mall";
  floor.name = "F1";
  floor.geojson = "{\"type\":\"FeatureCollection\",\"features\":[]}";
  ASSERT_TRUE(store->PutFloor(floor).ok());
  absl::StatusOr<MapVersion> third = store->Publish("old-mall", "third", {});
  ASSERT_TRUE(third.ok()) << third.status();
  EXPECT_EQ(third->version, 3);
  EXPECT_EQ(third->floors, 1);

  RawDb raw(path_);
  EXPECT_EQ(raw.QueryText("SELECT value FROM meta WHERE key = 'version'"),
            std::to_string(Store::kCurrentSchemaVersion));
  EXPECT_EQ(raw.QueryText(
                "SELECT value FROM meta WHERE key = 'last_compatible_version'"),
            "2");
  EXPECT_EQ(raw.QueryText("SELECT count(*) FROM sqlite_schema WHERE name IN "
                          "('floors', 'landmarks', 'fingerprints', "
                          "'version_floors', 'version_landmarks', "
                          "'version_models', 'device_calibrations', "
                          "'device_models', 'fingerprints_by_floor')"),
            "9");
  EXPECT_EQ(raw.QueryText("PRAGMA foreign_key_check"), "<no row>");
}

TEST_F(StoreMigrationTest, MalformedMetaIsRefused) {
  WriteV1File();
  {
    RawDb raw(path_);
    ASSERT_EQ(
        raw.Exec("UPDATE meta SET value = 'banana' WHERE key = 'version'"),
        SQLITE_OK);
  }
  absl::StatusOr<std::unique_ptr<Store>> store = Store::Open(path_);
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), absl::StatusCode::kDataLoss)
      << store.status();
  EXPECT_THAT(std::string(store.status().message()), HasSubstr("banana"));
}

// App keys (store_keys.cc): created with their quotas, listed per venue, revoked once, gone
// with their venue; bad fields and unknown venues refused.
TEST_F(StoreTest, ApiKeysLifecycle) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("mall")).ok());
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("other")).ok());
  ApiKeyRecord key;
  key.id = "0123456789abcdef";
  key.venue_id = "mall";
  key.name = "the mall's app";
  key.secret_sha256 = std::string(64, 'a');
  key.max_sessions = 500;
  key.requests_per_s = 50;
  absl::StatusOr<ApiKeyRecord> created = store_->CreateApiKey(key);
  ASSERT_TRUE(created.ok()) << created.status();
  EXPECT_EQ(created->created_unix_ms, now_ms_.load());
  EXPECT_EQ(created->revoked_unix_ms, 0);
  EXPECT_EQ(store_->CreateApiKey(key).status().code(), absl::StatusCode::kAlreadyExists);

  ApiKeyRecord bad = key;
  bad.id = "fedcba9876543210";
  bad.venue_id = "nowhere";
  EXPECT_EQ(store_->CreateApiKey(bad).status().code(), absl::StatusCode::kNotFound);
  bad.venue_id = "mall";
  for (auto change : std::vector<std::function<void(ApiKeyRecord*)>>{
           [](ApiKeyRecord* k) { k->id = "XYZ"; },
           [](ApiKeyRecord* k) { k->secret_sha256 = "short"; },
           [](ApiKeyRecord* k) { k->max_sessions = -1; },
           [](ApiKeyRecord* k) { k->bytes_per_s = std::nan(""); },
           [](ApiKeyRecord* k) { k->name = std::string(201, 'n'); }}) {
    ApiKeyRecord k = bad;
    change(&k);
    EXPECT_EQ(store_->CreateApiKey(k).status().code(), absl::StatusCode::kInvalidArgument);
  }

  ApiKeyRecord second = key;
  second.id = "00000000000000ff";
  second.venue_id = "other";
  ASSERT_TRUE(store_->CreateApiKey(second).ok());
  auto of_mall = store_->ListApiKeys("mall");
  ASSERT_TRUE(of_mall.ok());
  ASSERT_EQ(of_mall->size(), 1u);
  EXPECT_EQ((*of_mall)[0].name, "the mall's app");
  EXPECT_EQ((*of_mall)[0].max_sessions, 500);
  EXPECT_EQ((*of_mall)[0].requests_per_s, 50);
  EXPECT_EQ(store_->ListApiKeys("")->size(), 2u);

  now_ms_ += 1000;
  auto revoked = store_->RevokeApiKey("mall", key.id);
  ASSERT_TRUE(revoked.ok()) << revoked.status();
  EXPECT_EQ(revoked->revoked_unix_ms, now_ms_.load());
  now_ms_ += 1000;
  EXPECT_EQ(store_->RevokeApiKey("mall", key.id)->revoked_unix_ms, revoked->revoked_unix_ms);
  EXPECT_EQ(store_->RevokeApiKey("other", key.id).status().code(), absl::StatusCode::kNotFound);

  ASSERT_TRUE(store_->DeleteVenue("other").ok());
  EXPECT_EQ(store_->ListApiKeys("")->size(), 1u);
}

// A replica's copy of the admin's keys: all replaced at once, times kept, keys of venues it
// lacks skipped, nothing changed by a malformed record.
TEST_F(StoreTest, ReplaceApiKeysCopiesAnotherStoresKeys) {
  ASSERT_TRUE(store_->CreateVenue(MakeVenue("mall")).ok());
  ApiKeyRecord old_key;
  old_key.id = "0123456789abcdef";
  old_key.venue_id = "mall";
  old_key.secret_sha256 = std::string(64, 'a');
  ASSERT_TRUE(store_->CreateApiKey(old_key).ok());

  ApiKeyRecord copied = old_key;
  copied.id = "00000000000000aa";
  copied.secret_sha256 = std::string(64, 'b');
  copied.created_unix_ms = 123;
  copied.revoked_unix_ms = 456;
  ApiKeyRecord elsewhere = copied;
  elsewhere.id = "00000000000000bb";
  elsewhere.venue_id = "not-here";
  ASSERT_TRUE(store_->ReplaceApiKeys({copied, elsewhere}).ok());
  auto keys = store_->ListApiKeys("");
  ASSERT_TRUE(keys.ok());
  ASSERT_EQ(keys->size(), 1u);
  EXPECT_EQ((*keys)[0].id, copied.id);
  EXPECT_EQ((*keys)[0].created_unix_ms, 123);
  EXPECT_EQ((*keys)[0].revoked_unix_ms, 456);

  ApiKeyRecord bad = copied;
  bad.secret_sha256 = "short";
  EXPECT_EQ(store_->ReplaceApiKeys({old_key, bad}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->ListApiKeys("")->size(), 1u);
  ASSERT_TRUE(store_->ReplaceApiKeys({}).ok());
  EXPECT_TRUE(store_->ListApiKeys("")->empty());
}

}  // namespace
}  // namespace xins::mapstore
