// SPDX-License-Identifier: Apache-2.0
// Placeholder so the config library exists before its first real source; delete when one lands.
namespace labelpose::config_placeholder {
int anchor() { return 0; }
}  // namespace labelpose::config_placeholder
