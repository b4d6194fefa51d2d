// SPDX-License-Identifier: Apache-2.0
// Placeholder so the protocol library exists before its first real source; delete when one lands.
namespace labelpose::protocol_placeholder {
int anchor() { return 0; }
}  // namespace labelpose::protocol_placeholder
