// SPDX-License-Identifier: Apache-2.0
// `labelpose trigger`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int trigger_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose trigger: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
