#include "learner/bench.h"

namespace needlerl::learner {

int RunBench(std::ostream& out) {
  out << "{\"error\": \"bench learner is not built yet\"}\n";
  return 2;
}

}  // namespace needlerl::learner
