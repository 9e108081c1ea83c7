// A scratch directory for a test, removed with it: <tmp>/needlerl_<prefix>_<pid>_<n>.
#ifndef NEEDLERL_TESTS_SERVER_TEMP_DIR_H_
#define NEEDLERL_TESTS_SERVER_TEMP_DIR_H_

#include <unistd.h>

#include <filesystem>
#include <string>

namespace needlerl::server {

class TempDir {
 public:
  explicit TempDir(const std::string& prefix) {
    static int counter = 0;
    path_ =
        std::filesystem::temp_directory_path() /
        ("needlerl_" + prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_TESTS_SERVER_TEMP_DIR_H_
