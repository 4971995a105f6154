// SPDX-License-Identifier: BSD-3-Clause
// DepthSource that plays a list of depth files, in list order, through the project's
// readers (tools/io): 16-bit greyscale PNG holding metric depth (mm, or TUM RGB-D's
// 5000 per metre; 0 = no reading), binary PGM holding raw Kinect v1 disparity as
// libfreenect and the NYU toolbox write it, and organised PCD (x y z in metres). The
// format is chosen by extension (.png, .pgm, .pcd, any case).
//
// Frames are raw 11-bit disparity, like every DepthSource: PGM values are passed through;
// metric depth (PNG, PCD z) is encoded to the raw value whose calibration depth is
// nearest, so it comes back through calibration() quantised to the Kinect's disparity
// steps (about 3 mm at 1 m, 2.5 cm at 3 m), as the sensor would have delivered it. Depths
// outside the table's range become kRawDepthInvalid and are counted
// (pixels_out_of_range()), as are a little-endian PGM's damaged samples (beyond 11 bits:
// io::read_depth_pgm reads them as 2047). Files must be 640x480: larger ones are Errc::capacity_exceeded
// (the ring's frames are 640x480), smaller ones Errc::invalid_argument.
//
// Calibration: the caller's, else the Kinect fallback (hal/depth/kinect_model/depth_convert.hpp).
// Intrinsics: the caller's, else fitted to the first PCD in the list (an organised cloud
// says where each pixel looks: u = fx x/z + cx, v = fy y/z + cy, least squares), else the
// calibration's. PNG and PGM files carry no intrinsics.
//
// Pacing: as fast as asked (fps = 0), or frame k due k/fps after start() on the given
// Clock (tests use a ManualClock); the schedule runs on across loops; a frame held back
// by a full ring is delivered late, never skipped. device_ticks are synthetic (one Kinect
// frame period per frame: files carry no device clock).
//
// Loading and allocation: the io readers allocate a fresh buffer for every file they
// read. Loading::preload (default) reads and encodes every file in open(), so a malformed
// file fails open() and playback allocates nothing (N x 600 KB held). Loading::per_frame
// reads each file when it is due (constant memory, any list length) and so allocates per
// frame inside the readers; a file that turns out malformed or missing then is returned
// as an error from next_frame() and counted as a dropped frame, and the next call moves on.
// Either way open() checks that every listed file exists.
//
// Errors carry their whole message, naming the file, in the error's context (e.g.
// "frames/d-7.pgm: 320x240 is smaller than 640x480 (frames are Kinect v1 size)").
// Used by tests and a fuzz target; sqposed does not link it (it reads with tools/io).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/playback_source.hpp"

namespace sqpose::replay {

class DepthFileReplaySource final : public hal::PlaybackSource {
 public:
  enum class Loading : std::uint8_t { preload, per_frame };
  enum class IntrinsicsOrigin : std::uint8_t { caller, pcd_fit, calibration };
  struct Options {
    std::vector<std::string> files;       ///< Played in this order.
    double fps = 0;                       ///< Frames per second; 0 = as fast as asked.
    bool loop = false;
    double png_units_per_metre = 1000;    ///< 1000 = mm; 5000 = TUM RGB-D.
    Loading loading = Loading::preload;
    std::optional<hal::DepthIntrinsics> intrinsics;    ///< Overrides the file's / the table's.
    std::optional<hal::DepthCalibration> calibration;  ///< Default: Kinect fallback table.
  };

  explicit DepthFileReplaySource(Options options,
                                 const hal::Clock& clock = hal::SteadyClock::instance());

  /// Checks the list and every file's presence, fits intrinsics, preloads (Loading::preload).
  /// \return Errc::invalid_argument (empty list, unknown extension, bad fps or scale, a
  ///         malformed file when preloading), Errc::not_found (a file is missing),
  ///         Errc::capacity_exceeded (a file larger than 640x480); the context names the file.
  Status open();
  std::size_t file_count() const noexcept { return options_.files.size(); }

  /// start() opens first if needed, then plays from the first file.
  Status start() override;
  /// \return the next frame; Errc::timeout if the rate holds it back longer than timeout_ms;
  ///         Errc::busy if every ring slot is held (the file is not consumed);
  ///         per_frame only: the file's error (Errc::invalid_argument, Errc::not_found,
  ///         Errc::capacity_exceeded; counted dropped; the next call moves on);
  ///         Errc::unavailable when stopped or at the end of the list without loop.
  Result<hal::DepthFrame> next_frame(int timeout_ms) override;

  IntrinsicsOrigin intrinsics_origin() const noexcept { return intrinsics_origin_; }
  /// Metric depths (PNG, PCD) outside the calibration table's range and damaged PGM
  /// samples (beyond 11 bits in a little-endian frame), delivered as invalid.
  std::uint64_t pixels_out_of_range() const noexcept { return out_of_range_; }

  /// Reads one file into `out` (640x480 raw values). Also fits intrinsics into *fitted
  /// for a PCD when fitted != nullptr and the cloud allows it. Allocates (the io readers).
  /// \return pixels out of range, or the error, its context the full text naming the file.
  Result<std::size_t> read_file(const std::string& path, std::span<std::uint16_t> out,
                                std::optional<hal::DepthIntrinsics>* fitted = nullptr) const;

 private:
  std::uint16_t encode_metres(float z, std::size_t& out_of_range) const noexcept;

  Options options_;
  // The valid (metres, raw) pairs of the table, sorted by metres: the inverse for encoding.
  std::vector<std::pair<float, std::uint16_t>> inverse_;
  std::vector<std::vector<std::uint16_t>> preloaded_;
  std::vector<std::uint32_t> preload_out_of_range_;
  bool opened_ = false;
  IntrinsicsOrigin intrinsics_origin_ = IntrinsicsOrigin::calibration;
  hal::MonoNs period_ns_ = 0;
  std::size_t next_ = 0;       // index into files
  std::uint64_t due_index_ = 0;  // frames scheduled since start()
  std::uint64_t out_of_range_ = 0;
};

}  // namespace sqpose::replay
