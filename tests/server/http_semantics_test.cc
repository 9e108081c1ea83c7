// HTTP semantics of the API (issue 20): byte ranges on checkpoint downloads, Repr-Digest, entity
// tags and 304, 405 with Allow. The parsers alone, then against a real server on a free port; and
// a Range on a plain httplib server cutting no error body.
#include <httplib.h>
#include <zlib.h>

#include <fstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/common/files.h"
#include "server/http/http_error.h"
#include "server/http/http_guard.h"
#include "server/http/http_route.h"
#include "server/http/http_semantics.h"
#include "tests/server/raw_http.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

TEST(ParseRangeTest, OneRangeIsServedAndClampedToTheEnd) {
  struct Case {
    const char* header;
    RangeRequest::Kind kind;
    uint64_t first = 0, last = 0;
  };
  const std::vector<Case> cases = {
      {"bytes=0-99", RangeRequest::kPartial, 0, 99},
      {"bytes=100-199", RangeRequest::kPartial, 100, 199},
      {"bytes=900-5000", RangeRequest::kPartial, 900, 999},  // last clamped to the end
      {"bytes=999-999", RangeRequest::kPartial, 999, 999},
      {"bytes=500-", RangeRequest::kPartial, 500, 999},
      {"bytes=-10", RangeRequest::kPartial, 990, 999},
      {"bytes=-5000", RangeRequest::kPartial, 0, 999},  // a suffix longer than the file: all
      {"Bytes=1-2", RangeRequest::kPartial, 1, 2},      // the unit in any case
      {" bytes=1-2,", RangeRequest::kPartial, 1, 2},    // empty list elements are skipped
      {"bytes=0-99999999999999999999999", RangeRequest::kPartial, 0, 999},
      {"bytes=1000-", RangeRequest::kUnsatisfiable},
      {"bytes=1000-2000", RangeRequest::kUnsatisfiable},
      {"bytes=99999999999999999999999-", RangeRequest::kUnsatisfiable},
      {"bytes=-0", RangeRequest::kUnsatisfiable},
      // Ignored: absent, several ranges, malformed, invalid (first > last), another unit.
      {"", RangeRequest::kWhole},
      {"bytes=0-1,5-6", RangeRequest::kWhole},
      {"bytes=0-1, 2000-", RangeRequest::kWhole},
      {"bytes=x", RangeRequest::kWhole},
      {"bytes=", RangeRequest::kWhole},
      {"bytes=-", RangeRequest::kWhole},
      {"bytes=5-2", RangeRequest::kWhole},
      {"bytes=1 - 2", RangeRequest::kWhole},
      {"bytes=+1-2", RangeRequest::kWhole},
      {"bytes 0-1", RangeRequest::kWhole},
      {"items=0-1", RangeRequest::kWhole},
  };
  for (const Case& c : cases) {
    RangeRequest r = ParseRange(c.header, 1000);
    EXPECT_EQ(r.kind, c.kind) << c.header;
    if (c.kind != RangeRequest::kPartial) continue;
    EXPECT_EQ(r.first, c.first) << c.header;
    EXPECT_EQ(r.last, c.last) << c.header;
  }
  EXPECT_EQ(ParseRange("bytes=-1", 0).kind, RangeRequest::kUnsatisfiable);
  EXPECT_EQ(ParseRange("bytes=0-", 0).kind, RangeRequest::kUnsatisfiable);
  EXPECT_EQ(ContentRange(ParseRange("bytes=900-5000", 1000), 1000), "bytes 900-999/1000");
  EXPECT_EQ(ContentRange(ParseRange("bytes=1000-", 1000), 1000), "bytes */1000");
}

TEST(ReprDigestTest, IsTheBase64OfTheRawSha256) {
  // Known values: SHA-256 of "abc" and of nothing (FIPS 180-2), base64 as RFC 4648.
  EXPECT_EQ(ReprDigestSha256(Sha256Hex("abc")),
            "sha-256=:ungWv48Bz+pBQUDeXa4iI7ADYaOWF3qctBD/YfIAFa0=:");
  EXPECT_EQ(ReprDigestSha256(Sha256Hex("")),
            "sha-256=:47DEQpj8HBSa+/TImW+5JCeuQeRkm5NMpJWZG3hSuFU=:");
  EXPECT_EQ(ReprDigestSha256("BA7816BF8F01CFEA414140DE5DAE2223B00361A396177A9CB410FF61F20015AD"),
            "sha-256=:ungWv48Bz+pBQUDeXa4iI7ADYaOWF3qctBD/YfIAFa0=:");
  EXPECT_EQ(ReprDigestSha256("abc"), "");
  EXPECT_EQ(ReprDigestSha256(std::string(64, 'g')), "");
}

TEST(AcceptsGzipTest, NegotiatesByCodingAndWeight) {
  EXPECT_TRUE(AcceptsGzip("gzip"));
  EXPECT_TRUE(AcceptsGzip("gzip, deflate, br, zstd"));  // what Chromium sends
  EXPECT_TRUE(AcceptsGzip("br;q=1.0, GZIP;q=0.5"));
  EXPECT_TRUE(AcceptsGzip("x-gzip"));
  EXPECT_TRUE(AcceptsGzip("*"));
  EXPECT_TRUE(AcceptsGzip(" deflate , gzip ; q=0.001"));
  EXPECT_FALSE(AcceptsGzip(""));  // no field: identity
  EXPECT_FALSE(AcceptsGzip("identity"));
  EXPECT_FALSE(AcceptsGzip("br, deflate"));
  EXPECT_FALSE(AcceptsGzip("gzip;q=0"));
  EXPECT_FALSE(AcceptsGzip("gzip;q=0.000"));
  EXPECT_FALSE(AcceptsGzip("*;q=0"));
  EXPECT_FALSE(AcceptsGzip("gzip;q=0, *"));  // a coding listed is judged by its own weight
  EXPECT_TRUE(AcceptsGzip("gzip, *;q=0"));
}

TEST(NoneMatchTest, ComparesEntityTagsWeakly) {
  const std::string etag = StrongETag("abc");
  EXPECT_EQ(etag, "\"abc\"");
  for (const char* hit :
       {"\"abc\"", "W/\"abc\"", "\"x\", \"abc\"", "\"x\",W/\"abc\"", "*", " * ", " \"abc\" "}) {
    EXPECT_TRUE(NoneMatch(hit, etag)) << hit;
  }
  for (const char* miss :
       {"", "\"abcd\"", "\"ab\"", "abc", "\"abc", "W/abc", "\"x\" y, \"abc\"", "\"\""}) {
    EXPECT_FALSE(NoneMatch(miss, etag)) << miss;
  }
}

// The entity tag a content hash gives: the hex SHA-256 of `content`, quoted.
std::string HashTag(const std::string& content) {
  std::string tag = "\"";
  tag += Sha256Hex(content);
  tag += '"';
  return tag;
}

// A finished prior job of 400 steps: its final checkpoint holds "400".
class HttpSemanticsTest : public ServerFixture {
 protected:
  std::string FinalCheckpointPath() {
    int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 400}}}});
    WaitState(id, "succeeded");
    json list = Get("/api/v1/jobs/" + std::to_string(id) + "/checkpoints")["checkpoints"];
    EXPECT_EQ(list.back()["sha256"], Sha256Hex("400"));  // the listing keeps hex
    return list.back()["url"];
  }
  std::string Request(const std::string& method, const std::string& target,
                      const std::string& headers = "") {
    return method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port_) +
           "\r\nAuthorization: Bearer " + kToken + "\r\n" + headers + "\r\n";
  }
  // The value of header `name` in a raw response head ("" when absent).
  static std::string Header(const RawResponse& r, const std::string& name) {
    const std::string key = "\r\n" + name + ": ";
    size_t at = r.head.find(key);
    if (at == std::string::npos) return "";
    at += key.size();
    return r.head.substr(at, r.head.find("\r\n", at) - at);
  }
};

TEST_F(HttpSemanticsTest, ACheckpointRangeIs206WithExactlyThoseBytes) {
  const std::string path = FinalCheckpointPath();
  auto whole = client_->Get(path);
  ASSERT_TRUE(whole);
  EXPECT_EQ(whole->status, 200);
  EXPECT_EQ(whole->body, "400");
  EXPECT_EQ(whole->get_header_value("Accept-Ranges"), "bytes");
  EXPECT_FALSE(whole->has_header("Content-Range"));
  // RFC 9530: the raw SHA-256 in base64 as a byte sequence; the listing's hex stays as it was.
  const std::string digest = "sha-256=:JtIoZj8TqIWSoS0Wz5WHyqsDiLJi1tnxJu1i+TM6ypQ=:";
  EXPECT_EQ(whole->get_header_value("Repr-Digest"), digest);
  EXPECT_FALSE(whole->has_header("Digest"));
  EXPECT_EQ(whole->get_header_value("X-Checkpoint-Sha256"), Sha256Hex("400"));
  struct Case {
    const char* range;
    const char* content_range;
    const char* body;
  };
  for (const Case& c : std::vector<Case>{{"bytes=0-1", "bytes 0-1/3", "40"},
                                         {"bytes=1-", "bytes 1-2/3", "00"},
                                         {"bytes=-1", "bytes 2-2/3", "0"},
                                         {"bytes=1-99", "bytes 1-2/3", "00"},
                                         {"bytes=-99", "bytes 0-2/3", "400"}}) {
    auto part = client_->Get(path, {{"Range", c.range}});
    ASSERT_TRUE(part) << c.range;
    EXPECT_EQ(part->status, 206) << c.range;
    EXPECT_EQ(part->get_header_value("Content-Range"), c.content_range) << c.range;
    EXPECT_EQ(part->body, c.body) << c.range;
    EXPECT_EQ(part->get_header_value("Accept-Ranges"), "bytes") << c.range;
    // The checksum headers describe the whole file, as in the 200.
    EXPECT_EQ(part->get_header_value("X-Checkpoint-Sha256"), Sha256Hex("400")) << c.range;
    EXPECT_EQ(part->get_header_value("Repr-Digest"), digest) << c.range;
  }
  // A resumed download (curl -C -): what it had plus the rest is the file.
  auto rest = client_->Get(path, {{"Range", "bytes=2-"}});
  EXPECT_EQ(std::string("40") + rest->body, whole->body);
  // The field's name in any case, on each request of a kept-alive connection.
  int fd = RawConnect(port_);
  for (auto [field, body] : std::vector<std::pair<std::string, std::string>>{
           {"RANGE: bytes=0-0", "4"}, {"range: bytes=1-1", "0"}, {"Range:bytes=0-1", "40"}}) {
    ASSERT_TRUE(RawSend(fd, Request("GET", path, field + "\r\n")));
    RawResponse r = RawRead(fd, std::chrono::seconds(10));
    EXPECT_EQ(r.status, 206) << field << "\n" << r.head;
    EXPECT_EQ(r.body, body) << field;
  }
  ::close(fd);
}

TEST_F(HttpSemanticsTest, AnUnsatisfiableRangeIs416WithTheSize) {
  const std::string path = FinalCheckpointPath();
  for (const char* range : {"bytes=3-", "bytes=3-10", "bytes=-0"}) {
    RawResponse r =
        RawExchange(port_, Request("GET", path, std::string("Range: ") + range + "\r\n"));
    EXPECT_EQ(r.status, 416) << range << "\n" << r.head;
    EXPECT_EQ(Header(r, "Content-Range"), "bytes */3") << r.head;
    EXPECT_EQ(Header(r, "Accept-Ranges"), "bytes") << r.head;
    json body = json::parse(r.body, nullptr, false);
    EXPECT_EQ(body["error"]["code"], "range_not_satisfiable") << r.body;
    EXPECT_EQ(body["error"]["field"], "Range") << r.body;
  }
}

TEST_F(HttpSemanticsTest, SeveralOrMalformedRangesAreIgnored) {
  const std::string path = FinalCheckpointPath();
  for (const char* range :
       {"bytes=0-0,2-2", "bytes=x", "bytes=2-1", "items=0-1", "bytes=0-1,5-2", "bytes=-"}) {
    RawResponse r =
        RawExchange(port_, Request("GET", path, std::string("Range: ") + range + "\r\n"));
    EXPECT_EQ(r.status, 200) << range << "\n" << r.head;
    EXPECT_EQ(r.body, "400") << range;
    EXPECT_EQ(Header(r, "Content-Range"), "") << range;
    EXPECT_EQ(Header(r, "Accept-Ranges"), "bytes") << range;
  }
  // Other routes ignore a Range, whatever it holds; their bodies are never cut.
  for (const char* range : {"bytes=0-1", "bytes=x", "bytes=99999-", "bytes=0-1,2-3"}) {
    RawResponse r =
        RawExchange(port_, Request("GET", "/healthz", std::string("Range: ") + range + "\r\n"));
    EXPECT_EQ(r.status, 200) << range << "\n" << r.head;
    EXPECT_TRUE(json::parse(r.body, nullptr, false).is_object()) << range << ": " << r.body;
    RawResponse missing = RawExchange(
        port_, Request("GET", "/api/v1/jobs/999", std::string("range: ") + range + "\r\n"));
    EXPECT_EQ(missing.status, 404) << range << "\n" << missing.head;
    EXPECT_TRUE(json::parse(missing.body, nullptr, false).is_object()) << range;
  }
}

TEST_F(HttpSemanticsTest, ACheckpointHasAStrongETagAndIfNoneMatchIs304) {
  const std::string path = FinalCheckpointPath();
  const std::string etag = HashTag("400");
  auto whole = client_->Get(path);
  ASSERT_TRUE(whole);
  EXPECT_EQ(whole->get_header_value("ETag"), etag);
  for (const std::string& match : {etag, "W/" + etag, "\"other\", " + etag, std::string("*")}) {
    // (before Range: a cache that has the file needs no part of it)
    RawResponse r = RawExchange(
        port_, Request("GET", path, "If-None-Match: " + match + "\r\nRange: bytes=0-0\r\n"));
    EXPECT_EQ(r.status, 304) << match << "\n" << r.head;
    EXPECT_EQ(r.body, "") << match;
    EXPECT_EQ(Header(r, "ETag"), etag) << r.head;
  }
  auto changed = client_->Get(path, {{"If-None-Match", HashTag("401")}});
  EXPECT_EQ(changed->status, 200);
  EXPECT_EQ(changed->body, "400");
  // If-Range: the range only of this very file, else all of it.
  auto same = client_->Get(path, {{"Range", "bytes=1-"}, {"If-Range", etag}});
  EXPECT_EQ(same->status, 206);
  EXPECT_EQ(same->body, "00");
  for (const char* other : {"\"other\"", "W/\"x\"", "Tue, 15 Nov 1994 08:12:31 GMT"}) {
    auto all = client_->Get(path, {{"Range", "bytes=1-"}, {"If-Range", other}});
    EXPECT_EQ(all->status, 200) << other;
    EXPECT_EQ(all->body, "400") << other;
  }
}

// The bytes a gzip member decompresses to ("" when they are not one).
std::string Gunzip(const std::string& bytes) {
  z_stream z{};
  if (inflateInit2(&z, 15 + 16) != Z_OK) return "";
  std::string out;
  char buffer[16384];
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  int status = Z_OK;
  while (status == Z_OK) {
    z.next_out = reinterpret_cast<Bytef*>(buffer);
    z.avail_out = sizeof buffer;
    status = inflate(&z, Z_NO_FLUSH);
    out.append(buffer, sizeof buffer - z.avail_out);
  }
  inflateEnd(&z);
  return status == Z_STREAM_END ? out : "";
}

TEST_F(HttpSemanticsTest, StaticFilesAreRevalidatedByTheirContentHash) {
  // Below 1 KiB a file goes out as it is, whatever the client accepts: one form, no Vary.
  const std::string small = "console.log(1);";
  std::ofstream(dir_ / "web" / "app.js") << small;
  RawResponse first =
      RawExchange(port_, Request("GET", "/app.js", "Accept-Encoding: gzip, br\r\n"));
  EXPECT_EQ(first.status, 200);
  const std::string etag = HashTag(small);
  EXPECT_EQ(Header(first, "ETag"), etag) << first.head;
  EXPECT_EQ(Header(first, "Cache-Control"), "no-cache") << first.head;
  EXPECT_EQ(Header(first, "Content-Encoding"), "") << first.head;
  EXPECT_EQ(Header(first, "Vary"), "") << first.head;
  EXPECT_EQ(first.body, small);
  RawResponse again =
      RawExchange(port_, Request("GET", "/app.js", "If-None-Match: " + etag + "\r\n"));
  EXPECT_EQ(again.status, 304) << again.head;
  EXPECT_EQ(again.body, "");
  EXPECT_EQ(Header(again, "ETag"), etag);
  EXPECT_EQ(Header(again, "Cache-Control"), "no-cache");
  // A changed file has a new tag; the old one no longer matches.
  std::ofstream(dir_ / "web" / "app.js") << "console.log(2);";
  auto changed = client_->Get("/app.js", {{"If-None-Match", etag}});
  EXPECT_EQ(changed->status, 200);
  EXPECT_EQ(changed->body, "console.log(2);");
  EXPECT_EQ(changed->get_header_value("ETag"), HashTag("console.log(2);"));
  // The placeholder page too.
  auto page = client_->Get("/");
  auto cached = client_->Get("/", {{"If-None-Match", page->get_header_value("ETag")}});
  EXPECT_EQ(cached->status, 304);
}

TEST_F(HttpSemanticsTest, StaticTextIsSentGzippedToWhoAcceptsItEachFormWithItsOwnTag) {
  std::string large;
  for (int i = 0; i < 4000; ++i)
    large += "export const line" + std::to_string(i) + " = " + std::to_string(i * i) + ";\n";
  std::ofstream(dir_ / "web" / "three.js") << large;
  RawResponse zipped =
      RawExchange(port_, Request("GET", "/three.js", "Accept-Encoding: gzip, deflate, br\r\n"));
  EXPECT_EQ(zipped.status, 200) << zipped.head;
  EXPECT_EQ(Header(zipped, "Content-Encoding"), "gzip") << zipped.head;
  EXPECT_EQ(Header(zipped, "Vary"), "Accept-Encoding");
  EXPECT_EQ(Header(zipped, "Cache-Control"), "no-cache");
  EXPECT_LT(zipped.body.size(), large.size() / 3);
  EXPECT_EQ(Header(zipped, "Content-Length"), std::to_string(zipped.body.size()));
  EXPECT_EQ(Gunzip(zipped.body), large);
  const std::string gzip_tag = Header(zipped, "ETag");
  EXPECT_NE(gzip_tag, HashTag(large));  // a strong tag names one sequence of bytes
  // The same bytes again (compressed once), and a 304 for their tag.
  RawResponse twice = RawExchange(port_, Request("GET", "/three.js", "Accept-Encoding: gzip\r\n"));
  EXPECT_EQ(twice.body, zipped.body);
  RawResponse fresh = RawExchange(
      port_,
      Request("GET", "/three.js", "Accept-Encoding: gzip\r\nIf-None-Match: " + gzip_tag + "\r\n"));
  EXPECT_EQ(fresh.status, 304) << fresh.head;
  EXPECT_EQ(fresh.body, "");
  EXPECT_EQ(Header(fresh, "ETag"), gzip_tag);
  EXPECT_EQ(Header(fresh, "Vary"), "Accept-Encoding");
  // Refused or not asked for: the identity form and its tag; the gzip tag then matches nothing.
  for (const std::string& accept : {std::string(), std::string("Accept-Encoding: identity\r\n"),
                                    std::string("Accept-Encoding: gzip;q=0, br\r\n")}) {
    RawResponse plain = RawExchange(
        port_, Request("GET", "/three.js", accept + "If-None-Match: " + gzip_tag + "\r\n"));
    EXPECT_EQ(plain.status, 200) << accept;
    EXPECT_EQ(Header(plain, "Content-Encoding"), "") << accept;
    EXPECT_EQ(Header(plain, "Vary"), "Accept-Encoding") << accept;
    EXPECT_EQ(Header(plain, "ETag"), HashTag(large)) << accept;
    EXPECT_EQ(plain.body, large) << accept;
  }
  RawResponse plain_fresh =
      RawExchange(port_, Request("GET", "/three.js", "If-None-Match: " + HashTag(large) + "\r\n"));
  EXPECT_EQ(plain_fresh.status, 304);
  // A change is picked up: new bytes, new tags.
  std::ofstream(dir_ / "web" / "three.js") << large << "// more\n";
  RawResponse changed = RawExchange(
      port_,
      Request("GET", "/three.js", "Accept-Encoding: gzip\r\nIf-None-Match: " + gzip_tag + "\r\n"));
  EXPECT_EQ(changed.status, 200);
  EXPECT_EQ(Gunzip(changed.body), large + "// more\n");
  EXPECT_NE(Header(changed, "ETag"), gzip_tag);
}

TEST_F(HttpSemanticsTest, ALibraryNamedWithItsInstalledVersionIsCachedForAYear) {
  const auto lib = dir_ / "web" / "node_modules" / "lib";
  std::filesystem::create_directories(lib / "dist");
  std::ofstream(lib / "package.json") << R"({"name": "lib", "version": "1.2.3"})";
  std::ofstream(lib / "dist" / "lib.js") << "export default 1;";
  auto versioned = client_->Get("/node_modules/lib@1.2.3/dist/lib.js");
  ASSERT_TRUE(versioned);
  EXPECT_EQ(versioned->status, 200);
  EXPECT_EQ(versioned->body, "export default 1;");
  EXPECT_EQ(versioned->get_header_value("Cache-Control"), "public, max-age=31536000, immutable");
  EXPECT_EQ(versioned->get_header_value("ETag"), HashTag("export default 1;"));
  // Another version is not what is installed: nothing, rather than other bytes under its name.
  auto other = client_->Get("/node_modules/lib@1.2.4/dist/lib.js");
  EXPECT_EQ(other->status, 404);
  EXPECT_EQ(client_->Get("/node_modules/nolib@1.0.0/x.js")->status, 404);
  // Without a version the same file may change under its URL: revalidated.
  auto plain = client_->Get("/node_modules/lib/dist/lib.js");
  EXPECT_EQ(plain->status, 200);
  EXPECT_EQ(plain->get_header_value("Cache-Control"), "no-cache");
  // A version in the path does not let it out of web/.
  EXPECT_EQ(client_->Get("/node_modules/lib@1.2.3/../../../etc/passwd")->status, 400);
}

TEST_F(HttpSemanticsTest, AWrongMethodOnAKnownPathIs405WithAllow) {
  int64_t id = Submit({{"kind", "prior"}, {"config", {{"steps", 5}}}});
  const std::string job = "/api/v1/jobs/" + std::to_string(id);
  struct Case {
    std::string method, target, allow;
  };
  const std::vector<Case> cases = {
      {"PUT", "/api/v1/jobs", "GET, HEAD, POST"},
      {"PATCH", "/api/v1/jobs", "GET, HEAD, POST"},
      {"DELETE", "/api/v1/jobs", "GET, HEAD, POST"},
      {"OPTIONS", "/api/v1/jobs", "GET, HEAD, POST"},
      {"PUT", job, "GET, HEAD, DELETE"},
      {"PATCH", job, "GET, HEAD, DELETE"},
      {"POST", job, "GET, HEAD, DELETE"},
      {"GET", job + "/cancel", "POST"},
      {"HEAD", job + "/retry", "POST"},
      {"DELETE", "/api/v1/checkpoints/1", "GET, HEAD"},
      {"PUT", "/api/v1/work/1/episode-log", "GET, HEAD, POST"},
      {"POST", "/healthz", "GET, HEAD"},
      {"OPTIONS", "/metrics", "GET, HEAD"},
      {"PUT", "/index.html", "GET, HEAD"},  // the dashboard's files
  };
  for (const Case& c : cases) {
    RawResponse r = RawExchange(port_, Request(c.method, c.target));
    EXPECT_EQ(r.status, 405) << c.method << " " << c.target << "\n" << r.head;
    EXPECT_EQ(Header(r, "Allow"), c.allow) << c.method << " " << c.target;
    if (c.method == "HEAD") continue;
    json body = json::parse(r.body, nullptr, false);
    EXPECT_EQ(body["error"]["code"], "method_not_allowed") << r.body;
    EXPECT_NE(body["error"]["message"].get<std::string>().find(c.allow), std::string::npos)
        << r.body;
  }
  // With a JSON body the answer is the same, and the connection serves the next request.
  int fd = RawConnect(port_);
  ASSERT_TRUE(RawSend(
      fd, Request("PUT", job, "Content-Type: application/json\r\nContent-Length: 2\r\n") + "{}"));
  EXPECT_EQ(RawRead(fd, std::chrono::seconds(10)).status, 405);
  ASSERT_TRUE(RawSend(fd, Request("GET", job)));
  EXPECT_EQ(RawRead(fd, std::chrono::seconds(10)).status, 200);
  ::close(fd);
  // A path no route serves stays 404 whatever the method.
  for (const char* method : {"GET", "PUT", "PATCH", "DELETE", "OPTIONS", "POST"}) {
    RawResponse r = RawExchange(port_, Request(method, "/api/v1/nothing"));
    EXPECT_EQ(r.status, 404) << method << "\n" << r.head;
    EXPECT_EQ(Header(r, "Allow"), "") << method;
  }
}

class CorsMethodsTest : public HttpSemanticsTest {
  void ConfigureApi(ApiOptions& options) override {
    options.allowed_origins = {"http://tools.example:3000"};
  }
};

TEST_F(CorsMethodsTest, OnlyAPreflightOptionsIsAnswered) {
  const std::string origin = "Origin: http://tools.example:3000\r\n";
  RawResponse preflight = RawExchange(
      port_,
      Request("OPTIONS", "/api/v1/jobs", origin + "Access-Control-Request-Method: POST\r\n"));
  EXPECT_EQ(preflight.status, 204) << preflight.head;
  EXPECT_EQ(Header(preflight, "Access-Control-Allow-Origin"), "http://tools.example:3000");
  EXPECT_EQ(Header(preflight, "Access-Control-Allow-Methods"), "GET, POST, DELETE");
  // From the same origin, an OPTIONS that is no preflight is a method the path lacks.
  RawResponse plain = RawExchange(port_, Request("OPTIONS", "/api/v1/jobs", origin));
  EXPECT_EQ(plain.status, 405) << plain.head;
  EXPECT_EQ(Header(plain, "Allow"), "GET, HEAD, POST");
  EXPECT_EQ(Header(plain, "Access-Control-Allow-Origin"), "http://tools.example:3000");
}

// On a server that lets httplib parse a Range field (a plain httplib::Server: GuardedServer
// renames the field before httplib sees it), the guard still forgets the parsed ranges
// (DropParsedRanges, httplib_adapter.h), so an error body goes out whole with its own status;
// httplib would otherwise cut it to the range.
TEST(PlainServerRangeTest, AnErrorBodyIsNotCutToTheRange) {
  httplib::Server server;
  GuardServer(server, GuardOptions{});
  AddRoute(server, RouteInfo{"GET", "/missing"}, 0, BodyLimits{1024, 1024},
           [](const httplib::Request&, httplib::Response&) {
             throw ApiError(ErrorCode::kNotFound, "nothing is served at this path");
           });
  const int port = server.bind_to_any_port("127.0.0.1");
  ASSERT_GT(port, 0);
  std::thread serving([&] { server.listen_after_bind(); });
  httplib::Client client("127.0.0.1", port);
  auto res = client.Get("/missing", {{"Range", "bytes=0-3"}});
  server.stop();
  serving.join();
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 404);
  json body = json::parse(res->body, nullptr, false);
  ASSERT_TRUE(body.is_object()) << "the error body was cut: \"" << res->body << "\"";
  EXPECT_EQ(body["error"]["code"], "not_found");
}

}  // namespace
}  // namespace needlerl::server
