// needlerl's command line (CLI11): every subcommand's options, the config file and environment
// variables behind them, and what a parse error prints and exits with. main.cc only calls
// RunCommandLine.
//
// Where a value comes from, first match wins: the command line; the config file (--config FILE,
// else $NEEDLERL_CONFIG, else $XDG_CONFIG_HOME/needlerl/config.toml when it exists; TOML, one
// section per subcommand: [serve] listen = "0.0.0.0:8080", [job] url = "..."); the environment
// (NEEDLERL_LISTEN, NEEDLERL_DATA, NEEDLERL_WORKERS, NEEDLERL_WEB, NEEDLERL_URL, ...); the
// install's default (install_paths.h).
//
// Exit codes are base/exit_codes.h's: a parse error of any subcommand is a usage error (2) with
// a message naming the subcommand and the option or value at fault; a config file that cannot
// be read is a configuration error (78).
//
// Thread safety: call once, from main.
#ifndef NEEDLERL_SERVER_CLI_COMMANDS_H_
#define NEEDLERL_SERVER_CLI_COMMANDS_H_

namespace needlerl::server {

// Parses argv, runs the subcommand it names, and returns the process's exit code.
int RunCommandLine(int argc, char** argv);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_CLI_COMMANDS_H_
