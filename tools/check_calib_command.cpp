// SPDX-License-Identifier: Apache-2.0
// `labelpose check-calib`: placeholder until its issue lands.
#include <cstdio>

#include "tools/commands.hpp"

namespace labelpose::tools {

int check_calib_command(const Args& /*args*/) {
  std::fprintf(stderr, "labelpose check-calib: not implemented yet\n");
  return 2;
}

}  // namespace labelpose::tools
