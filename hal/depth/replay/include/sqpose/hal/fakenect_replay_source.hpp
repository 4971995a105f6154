// SPDX-License-Identifier: BSD-3-Clause
// DepthSource that plays a libfreenect "fakenect" recording: a directory with an index
// file (one name per line, in playback order) and depth frames named
// d-<wall seconds>-<device ticks>.pgm. Each depth file is "P5 640 480 65535\n" followed by
// 640x480 11-bit values stored as *little-endian* u16, whatever the PGM header implies
// (verified on a real recording); it must not be read with a standard PGM decoder.
// Accelerometer ("a-") and RGB ("r-") entries are skipped; depth entries whose file is
// missing or malformed count as dropped frames, as do gaps in the device clock.
// Pacing: as fast as asked, or at the recorded rate (wall-clock gaps reproduced on the
// given Clock, so tests run on simulated time).
// Allocation: open() (the index, the read buffer); none per frame.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/playback_source.hpp"

namespace sqpose::hal {

class FakenectReplaySource final : public PlaybackSource {
 public:
  enum class Pacing : std::uint8_t { as_fast_as_asked, recorded_rate };
  struct Options {
    std::string directory;
    std::string index_name = "INDEX.txt";
    Pacing pacing = Pacing::as_fast_as_asked;
    bool loop = false;
  };

  /// The calibration is the documented fallback (a fakenect directory without device.json
  /// carries no unit constants; reading device.json is not implemented).
  explicit FakenectReplaySource(Options options, const Clock& clock = SteadyClock::instance());

  /// Reads the index. \return Errc::not_found (no index file), Errc::invalid_argument (no
  ///         depth entries in it).
  Status open();
  std::size_t depth_entries() const noexcept { return entries_.size(); }

  Status start() override;
  /// \return the next frame; Errc::timeout if pacing holds it back longer than timeout_ms;
  ///         Errc::invalid_argument for a malformed file (the next call moves on; listed
  ///         files that are absent are skipped and counted as dropped frames);
  ///         Errc::busy if every ring slot is held (release frames);
  ///         Errc::unavailable at the end of a recording without loop (state() == ended).
  Result<DepthFrame> next_frame(int timeout_ms) override;

  /// Reads one fakenect depth file into `out` (640x480). Values above 2047 become 2047.
  /// \return the number of values clamped; Errc::not_found; Errc::invalid_argument for a
  ///         wrong header or a short file.
  static Result<std::size_t> read_depth_file(const char* path, std::span<std::uint16_t> out,
                                             std::span<std::uint8_t> scratch);

 private:
  struct Entry {
    std::string path;
    double wall_s = 0;
    std::uint32_t ticks = 0;
  };
  Options options_;
  std::vector<Entry> entries_;
  std::vector<std::uint8_t> scratch_;
  std::size_t next_ = 0;
  double start_wall_s_ = 0;
  bool have_last_ticks_ = false;
  std::uint32_t last_ticks_ = 0;
};

}  // namespace sqpose::hal
