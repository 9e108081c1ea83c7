// Versions and instruction set the learner was built with, for `needlerl version`.
#ifndef NEEDLERL_LEARNER_VERSION_H_
#define NEEDLERL_LEARNER_VERSION_H_

#include <string>

namespace needlerl::learner {

std::string EigenVersion();
// The widest vector instruction set this build was compiled for, e.g. "avx512f", "avx2", "sse2".
std::string VectorIsa();

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_VERSION_H_
