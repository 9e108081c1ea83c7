#include "server/cli/commands.h"

#include "server/cli/serve.h"
#include "server/jobs/runner.h"

namespace needlerl::server {

int Serve(const ServeOptions& options) {
  auto runner = MakeLearnerRunner();
  return ServeWith(options, *runner);
}

}  // namespace needlerl::server
