// SPDX-License-Identifier: Apache-2.0
// `labelpose grab`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int grab_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose grab: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
