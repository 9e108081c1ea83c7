// The dashboard's files from web/, as the daemon serves them: each file read, hashed and (when
// it is text of some size) gzip-compressed once, at its first request, and kept in memory until
// its size or modification time changes. So a page load costs no disk reads and no compression,
// and three.js (1.3 MB) goes out as 0.3 MB.
//
// Versioned library URLs: "node_modules/<name>@<version>/<rest>" names web/node_modules/<name>/
// <rest> when that package's package.json says `version` (index.html's import map names its
// libraries so). Its bytes can then never change, so it may be cached for a year without asking
// again (VersionedPath, kImmutableCache); every other file is "no-cache" with a strong ETag.
//
// Thread safety: StaticFiles is thread-safe (a mutex around the map; entries are immutable and
// shared). The free functions are pure.
#ifndef NEEDLERL_SERVER_STATIC_FILES_H_
#define NEEDLERL_SERVER_STATIC_FILES_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

namespace needlerl::server {

// Cache-Control of a versioned library file, and of everything else.
inline constexpr const char* kImmutableCache = "public, max-age=31536000, immutable";
inline constexpr const char* kRevalidateCache = "no-cache";

// One file as served: its bytes, their gzip form when that is worth sending, and the strong
// entity tag of each (the gzip one differs: it names other bytes).
struct StaticFile {
  std::string type;  // Content-Type
  std::string identity, identity_etag;
  std::string gzip, gzip_etag;  // both empty when the file is sent only as it is
  std::filesystem::file_time_type mtime;
  uintmax_t size = 0;
};

// What a relative path under web/ names: the path of the file to read and whether its URL
// carries the version of what it names.
struct StaticPath {
  std::string rel;  // relative to web/
  bool immutable = false;
};

// "node_modules/uplot@1.6.32/dist/uPlot.esm.js" -> {"node_modules/uplot/dist/uPlot.esm.js",
// immutable} when web/node_modules/uplot/package.json has version 1.6.32; std::nullopt when it
// has another (or none: the URL then names nothing here). Any other path is itself, not
// immutable.
std::optional<StaticPath> VersionedPath(const std::filesystem::path& web_dir,
                                        const std::string& rel);

// The Content-Type of a file by its extension.
std::string StaticContentType(const std::filesystem::path& file);

// `bytes` gzip-compressed (RFC 1952) at zlib's best compression.
std::string Gzip(std::string_view bytes);

class StaticFiles {
 public:
  // The file at `file` (a regular file, already known to lie inside web/), read and compressed
  // on first use and again when it changes; nullptr when it cannot be read.
  std::shared_ptr<const StaticFile> Get(const std::filesystem::path& file);

 private:
  std::mutex mu_;
  std::map<std::filesystem::path, std::shared_ptr<const StaticFile>> files_;  // GUARDED_BY(mu_)
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_STATIC_FILES_H_
