#include "server/commands.h"

#include "server/runner.h"
#include "server/serve.h"

namespace needlerl::server {

int Serve(const ServeOptions& options) {
  auto runner = MakeLearnerRunner();
  return ServeWith(options, *runner);
}

}  // namespace needlerl::server
