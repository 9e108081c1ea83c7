// Where needlerl finds its files and keeps its data when no option says, per install:
//
//   dashboard   <binary>/../share/needlerl/web    an installed binary (/usr/bin -> /usr/share)
//               <source>/web                      a binary in its build tree
//   data        $STATE_DIRECTORY                  the service (systemd's StateDirectory=:
//                                                 /var/lib/needlerl)
//               $XDG_DATA_HOME/needlerl           a user (else ~/.local/share/needlerl; without
//                                                 $HOME, /var/lib/needlerl)
//   config      $NEEDLERL_CONFIG, else $XDG_CONFIG_HOME/needlerl/config.toml (else
//               ~/.config/needlerl/config.toml), read when it exists
//
// A relative ./var or ./web is never a default: a daemon started by hand in some directory would
// otherwise serve no dashboard and scatter databases.
//
// Thread safety: pure functions of the environment and the file system.
#ifndef NEEDLERL_SERVER_INSTALL_PATHS_H_
#define NEEDLERL_SERVER_INSTALL_PATHS_H_

#include <string>

namespace needlerl::server {

// The dashboard directory as above (the first that holds index.html), or "" when none does.
std::string DefaultWebDir();

// The data directory as above.
std::string DefaultDataDir();

// The config file as above (it may not exist).
std::string DefaultConfigFile();

// Whether `web_dir` holds the dashboard (its index.html).
bool HasDashboard(const std::string& web_dir);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_INSTALL_PATHS_H_
