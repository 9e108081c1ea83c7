// needlerl: the command line. The subcommands, their options and exit codes are in
// cli_commands.h; nothing else lives here.
#include "learner/kernels.h"
#include "server/cli/cli_commands.h"

int main(int argc, char** argv) {
  // Before anything else: the BLAS's load-time threads would not block the daemon's signals.
  (void)needlerl::learner::kernels::Isa();
  return needlerl::server::RunCommandLine(argc, argv);
}
