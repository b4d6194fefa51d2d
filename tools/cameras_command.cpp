// SPDX-License-Identifier: Apache-2.0
// `labelpose cameras`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int cameras_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose cameras: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
