#include "sim/bench.h"

namespace needlerl::sim {

int RunBench(std::ostream& out) {
  out << "{\"error\": \"bench sim is not built yet\"}\n";
  return 2;
}

}  // namespace needlerl::sim
