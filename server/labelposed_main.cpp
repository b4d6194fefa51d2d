// SPDX-License-Identifier: Apache-2.0
// labelposed: placeholder entry point until the daemon issue lands.
#include <cstdio>

int main() {
  std::fprintf(stderr, "labelposed: not implemented yet\n");
  return 2;
}
