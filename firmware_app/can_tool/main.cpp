// SPDX-License-Identifier: BSD-3-Clause
// sqpose-can: see can_tool.hpp.
#include <fstream>
#include <iostream>

#include "can_tool.hpp"
#include "sqpose/hal/socketcan_link.hpp"

int main(int argc, char** argv) {
  using namespace sqpose;
  const char* usage =
      "usage: sqpose-can IFACE locate|track|learn|cancel|clear-faults [--base 0x680] [--frame base|camera]\n"
      "                  [--select nearest|largest|confident] [--class K] [--id N] [--timeout-ms N]\n"
      "                  [--listen-ms N]\n"
      "       sqpose-can IFACE monitor [--base 0x680] [--listen-ms N]\n"
      "       sqpose-can decode [FILE|-] [--base 0x680]   (candump output)\n";
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    std::cout << usage;
    return args.empty() ? 2 : 0;
  }
  if (args[0] == "decode") {
    protocol::MessageIds ids;
    std::string file = "-";
    for (std::size_t i = 1; i < args.size(); ++i) {
      if (args[i] == "--base" && i + 1 < args.size()) {
        ids.base = static_cast<std::uint16_t>(std::stoul(args[++i], nullptr, 0));
        if (!ids.validate().ok()) {
          std::cerr << "sqpose-can: " << ids.validate().detail() << "\n";
          return 2;
        }
      } else {
        file = args[i];
      }
    }
    if (file == "-") return can_tool::decode(std::cin, ids, std::cout);
    std::ifstream in(file);
    if (!in) {
      std::cerr << "sqpose-can: cannot open " << file << "\n";
      return 1;
    }
    return can_tool::decode(in, ids, std::cout);
  }
  can_tool::Options o;
  if (const std::string e = can_tool::parse(args, o); !e.empty()) {
    std::cerr << "sqpose-can: " << e << "\n" << usage;
    return 2;
  }
  hal::SocketCanLink link;
  if (const Status s = link.open(o.interface); !s.ok()) {
    std::cerr << "sqpose-can: " << o.interface << ": " << s.detail() << " (" << to_string(s.code()) << ")\n";
    return 1;
  }
  return can_tool::run(o, link, hal::SteadyClock::instance(), {}, std::cout);
}
