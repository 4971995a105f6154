// SPDX-License-Identifier: BSD-3-Clause
// `sqpose scene`: see scene_command.cpp and docs/scene.md.
#pragma once

#include <iosfwd>
#include <string_view>
#include <utility>
#include <vector>

namespace sqpose::cli {

/// Runs `sqpose scene` on already split arguments; returns the exit code (0 ok, 1 input,
/// 2 usage).
int cmd_scene(const std::vector<std::string_view>& positional,
              const std::vector<std::pair<std::string_view, std::string_view>>& flags,
              std::ostream& out, std::ostream& err);

}  // namespace sqpose::cli
