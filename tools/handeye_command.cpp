// SPDX-License-Identifier: Apache-2.0
// `labelpose handeye`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int handeye_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose handeye: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
