// SPDX-License-Identifier: BSD-3-Clause
// read_cloud: picks the PCD or PLY reader by extension or, failing that, by the first
// bytes of the file. The file is read once; an error's text is one line naming the file.
#include <algorithm>
#include <cctype>
#include <exception>
#include <filesystem>

#include "io_util.hpp"
#include "sqpose/io/cloud_io.hpp"

namespace sqpose::io {

Result<Cloud> read_cloud(const std::string& path) {
  try {
    std::string ext = std::filesystem::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    std::string bytes;
    if (Status s = detail::read_file(path, bytes); !s) return detail::fail(path, s.error());
    if (ext == ".pcd") return detail::parse_pcd(path, bytes);
    if (ext == ".ply") return detail::parse_ply(path, bytes);

    const std::string_view head(bytes);
    if (head.starts_with("ply\n") || head.starts_with("ply\r\n")) {
      return detail::parse_ply(path, bytes);
    }
    if (head.starts_with("# .PCD") || head.starts_with("VERSION")) {
      return detail::parse_pcd(path, bytes);
    }
    if (bytes.empty()) return detail::fail(path, "empty file");
    return detail::fail(path,
                        "unknown point-cloud format: the name does not end in .pcd or .ply and "
                        "the file starts with neither 'ply' nor a PCD header");
  } catch (const std::exception& e) {
    return detail::fail(path, std::string("cannot read point cloud: ") + e.what(), Errc::io);
  }
}

}  // namespace sqpose::io
