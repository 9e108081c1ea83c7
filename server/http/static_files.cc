#include "server/http/static_files.h"

#include <zlib.h>

#include <nlohmann/json.hpp>

#include "server/common/files.h"
#include "server/http/http_semantics.h"

namespace needlerl::server {

namespace fs = std::filesystem;

namespace {

// Text smaller than this goes out as it is: gzip's header and a round trip cost more than it saves.
constexpr uintmax_t kMinGzipBytes = 1024;

bool Compressible(const std::string& type) {
  return type.starts_with("text/") || type.starts_with("application/json") ||
         type == "image/svg+xml" || type == "application/wasm";
}

}  // namespace

std::optional<StaticPath> VersionedPath(const fs::path& web_dir, const std::string& rel) {
  constexpr std::string_view kModules = "node_modules/";
  if (!rel.starts_with(kModules)) return StaticPath{rel, false};
  const size_t name_end = rel.find('/', kModules.size());
  const std::string segment = rel.substr(kModules.size(), name_end - kModules.size());
  const size_t at = segment.find('@');
  // No version, or a scoped package ("@scope/name"): the path as it is.
  if (at == std::string::npos || at == 0 || name_end == std::string::npos) {
    return StaticPath{rel, false};
  }
  const std::string name = segment.substr(0, at), version = segment.substr(at + 1);
  const Result<std::string> text = ReadWholeFile(web_dir / "node_modules" / name / "package.json");
  if (!text.ok()) return std::nullopt;
  const nlohmann::json package = nlohmann::json::parse(*text, nullptr, false);
  if (!package.is_object() || package.value("version", "") != version) return std::nullopt;
  return StaticPath{std::string(kModules) + name + rel.substr(name_end), true};
}

std::string StaticContentType(const fs::path& path) {
  const std::string ext = path.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json" || ext == ".map") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".wasm") return "application/wasm";
  return "application/octet-stream";
}

std::string Gzip(std::string_view bytes) {
  z_stream z{};
  // 15 window bits + 16: a gzip header and trailer rather than zlib's.
  if (deflateInit2(&z, Z_BEST_COMPRESSION, Z_DEFLATED, 15 + 16, 9, Z_DEFAULT_STRATEGY) != Z_OK) {
    return {};
  }
  std::string out(deflateBound(&z, bytes.size()), '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  z.avail_in = static_cast<uInt>(bytes.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  const int status = deflate(&z, Z_FINISH);
  out.resize(z.total_out);
  deflateEnd(&z);
  return status == Z_STREAM_END ? out : std::string();
}

std::shared_ptr<const StaticFile> StaticFiles::Get(const fs::path& file) {
  std::error_code ec;
  const auto mtime = fs::last_write_time(file, ec);
  const uintmax_t size = ec ? 0 : fs::file_size(file, ec);
  if (ec) return nullptr;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = files_.find(file);
    if (it != files_.end() && it->second->mtime == mtime && it->second->size == size) {
      return it->second;
    }
  }
  // Read and compress outside the lock: two first requests may both do it, and one wins.
  Result<std::string> bytes = ReadWholeFile(file);
  if (!bytes.ok()) return nullptr;
  auto entry = std::make_shared<StaticFile>();
  entry->type = StaticContentType(file);
  entry->mtime = mtime;
  entry->size = size;
  const std::string hex = Sha256Hex(*bytes);
  entry->identity_etag = StrongETag(hex);
  if (Compressible(entry->type) && bytes->size() >= kMinGzipBytes) {
    std::string gzip = Gzip(*bytes);
    if (!gzip.empty() && gzip.size() < bytes->size()) {
      entry->gzip = std::move(gzip);
      entry->gzip_etag = StrongETag(hex.substr(0, 48) + "-gzip");
    }
  }
  entry->identity = std::move(*bytes);
  std::lock_guard<std::mutex> lock(mu_);
  files_[file] = entry;
  return entry;
}

}  // namespace needlerl::server
