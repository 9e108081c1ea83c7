// The store's aggregate reads for the API (store.h): the wall times of finished jobs.
#include <string>
#include <utility>
#include <vector>

#include "server/store.h"

namespace needlerl::server {

std::vector<std::pair<std::string, double>> Store::JobWallTimes() {
  Conn db = Acquire();
  Stmt s(*db,
         "SELECT kind, finished_at - started_at FROM jobs WHERE finished_at IS NOT NULL AND "
         "started_at IS NOT NULL AND state IN ('succeeded', 'failed', 'cancelled')");
  std::vector<std::pair<std::string, double>> out;
  while (s.Step()) out.emplace_back(s.Text(0), s.Real(1));
  return out;
}

}  // namespace needlerl::server
