#include "server/common/files.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;

struct FdCloser {
  int fd;
  ~FdCloser() {
    if (fd >= 0) ::close(fd);
  }
};

// The error of the call that failed with errno: a storage fault (no space, read-only) by its
// own code (base/status.h WriteError).
Status Errno(const std::string& what, const fs::path& path) {
  return WriteError(errno, what + " '" + path.string() + "'");
}

}  // namespace

Status WriteFileAtomic(const fs::path& path, std::string_view bytes) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec) {
    return WriteError(ec.value(), "cannot create directory '" + path.parent_path().string() + "'");
  }
  fs::path temp = path;
  temp += ".tmp";
  {
    FdCloser file{::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644)};
    if (file.fd < 0) return Errno("cannot create", temp);
    // A partial file would hold on to the space a full disk needs back.
    const auto fail = [&](const char* what) {
      const Status error = Errno(what, temp);
      ::unlink(temp.c_str());
      return error;
    };
    size_t written = 0;
    while (written < bytes.size()) {
      ssize_t n = ::write(file.fd, bytes.data() + written, bytes.size() - written);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return fail("cannot write");
      written += static_cast<size_t>(n);
    }
    if (::fsync(file.fd) != 0) return fail("cannot fsync");
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    const Status renamed = Errno("cannot rename to", path);
    ::unlink(temp.c_str());
    return renamed;
  }
  // The rename itself is durable only once the directory entry is.
  FdCloser dir{::open(path.parent_path().c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
  if (dir.fd < 0 || ::fsync(dir.fd) != 0)
    return Errno("cannot fsync directory", path.parent_path());
  return Status::Ok();
}

Result<std::string> ReadWholeFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError("cannot open '" + path.string() + "': " + std::strerror(errno));
  std::ostringstream out;
  out << in.rdbuf();
  if (in.bad()) return IoError("cannot read '" + path.string() + "': " + std::strerror(errno));
  return std::move(out).str();
}

std::string Sha256Hex(std::string_view bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
  EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr);
  EVP_DigestUpdate(ctx.get(), bytes.data(), bytes.size());
  EVP_DigestFinal_ex(ctx.get(), digest, &length);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < length; ++i) {
    hex += kHex[digest[i] >> 4];
    hex += kHex[digest[i] & 15];
  }
  return hex;
}

}  // namespace needlerl::server
