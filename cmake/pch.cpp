// SPDX-License-Identifier: Apache-2.0
// The empty file cmake/LabelposePch.cmake builds the shared precompiled headers with.
