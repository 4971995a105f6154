// SPDX-License-Identifier: BSD-3-Clause
// The `sqpose` tool: see commands.hpp and README.md.
#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) { return sqpose::cli::run(argc, argv, std::cout, std::cerr); }
