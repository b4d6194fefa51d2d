// SPDX-License-Identifier: Apache-2.0
// `labelpose detect`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int detect_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose detect: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
