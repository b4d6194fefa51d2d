// SPDX-License-Identifier: Apache-2.0
// Placeholder so the server library exists before its first real source; delete when one lands.
namespace labelpose::server_placeholder {
int anchor() { return 0; }
}  // namespace labelpose::server_placeholder
