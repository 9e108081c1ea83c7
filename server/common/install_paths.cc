#include "server/common/install_paths.h"

#include <cstdlib>
#include <filesystem>

namespace needlerl::server {

namespace fs = std::filesystem;

namespace {

std::string Env(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "";
}

// $XDG_<KIND>_HOME, else ~/<fallback> (the XDG base directory specification); "" without HOME.
fs::path XdgHome(const char* variable, const char* fallback) {
  if (std::string xdg = Env(variable); !xdg.empty() && fs::path(xdg).is_absolute()) return xdg;
  const std::string home = Env("HOME");
  return home.empty() ? fs::path() : fs::path(home) / fallback;
}

}  // namespace

bool HasDashboard(const std::string& web_dir) {
  std::error_code ec;
  return !web_dir.empty() && fs::is_regular_file(fs::path(web_dir) / "index.html", ec);
}

std::string DefaultWebDir() {
  const std::string source_dir = NEEDLERL_SOURCE_DIR;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "needlerl" / "web";
    if (HasDashboard(installed.string())) return installed.string();
  }
  if (!source_dir.empty() && HasDashboard((fs::path(source_dir) / "web").string())) {
    return (fs::path(source_dir) / "web").string();
  }
  return "";
}

std::string DefaultDataDir() {
  // systemd sets STATE_DIRECTORY for a unit with StateDirectory= (colon-separated when it
  // names several; the first is the daemon's).
  if (std::string state = Env("STATE_DIRECTORY"); !state.empty()) {
    return state.substr(0, state.find(':'));
  }
  const fs::path data = XdgHome("XDG_DATA_HOME", ".local/share");
  return data.empty() ? "/var/lib/needlerl" : (data / "needlerl").string();
}

std::string DefaultConfigFile() {
  if (std::string file = Env("NEEDLERL_CONFIG"); !file.empty()) return file;
  const fs::path config = XdgHome("XDG_CONFIG_HOME", ".config");
  return config.empty() ? "" : (config / "needlerl" / "config.toml").string();
}

}  // namespace needlerl::server
