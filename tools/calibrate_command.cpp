// SPDX-License-Identifier: Apache-2.0
// `labelpose calibrate`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int calibrate_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose calibrate: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
