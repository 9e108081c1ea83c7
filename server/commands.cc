#include "server/commands.h"

#include <iostream>

#include "server/runner.h"
#include "server/serve.h"

namespace needlerl::server {
namespace {

int NotBuiltYet(const char* what) {
  std::cerr << "needlerl: " << what << " is not built yet\n";
  return 2;
}

}  // namespace

int Serve(const ServeOptions& options) {
  if (options.executor != "local") return NotBuiltYet("the slurm executor");
  auto runner = MakeLearnerRunner();
  return ServeWith(options, *runner);
}
int Work(const WorkOptions&) { return NotBuiltYet("work"); }

}  // namespace needlerl::server
