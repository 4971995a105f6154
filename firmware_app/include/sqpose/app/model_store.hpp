// SPDX-License-Identifier: BSD-3-Clause
// Learned object models (LEARN): per slot 1..N the shape of a superquadric (its semi-axes,
// sorted, and exponents), persisted in one small text file with a checksum. Every store
// writes the whole file to FILE.tmp, fsyncs it, renames it over FILE and fsyncs the
// directory, so a power cut at any moment leaves either the old file or the new one, never
// a mixture; a torn or edited file fails its checksum on load and is reported, not used.
// Allocation: the path at construction; none in store() (stack buffers, POSIX I/O).
#pragma once

#include <array>
#include <string>

#include "sqpose/core/status.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::app {

struct Model {
  bool used = false;
  Vec3d semi_axes = Vec3d::Zero();  ///< ascending (object axes are not ordered by the fit)
  double e1 = 1, e2 = 1;
};

class ModelStore {
 public:
  static constexpr int kMaxSlots = 15;
  ModelStore(std::string path, int slots);

  /// Reads the file. A missing file is an empty store (ok). \return Errc::invalid_argument
  /// for a malformed file (implausible values included) or a checksum mismatch (the store
  /// stays empty), Errc::io for a read error (sys_errno set); the error's context says
  /// which file and why ("FILE: malformed line '...'"), and message() is that text.
  Status load();

  int slots() const noexcept { return slots_; }
  /// Slot k (1..slots). Slot 0 and out-of-range slots read as unused.
  const Model& slot(int k) const noexcept;

  /// Sets slot k and persists every slot atomically. On failure nothing changes, in memory
  /// or on disk. \return Errc::out_of_range (k), Errc::invalid_argument (a model that is not
  /// finite, semi-axes in [1e-5, 10] m and exponents in [1e-3, 10] (above the file's resolution); load() refuses such lines
  /// too), Errc::io (sys_errno set).
  Status store(int k, const Model& m) noexcept;

  /// Test hook: the next store() writes only `bytes` bytes of the temporary file and then
  /// stops as if the power was cut (no rename, no cleanup). -1: off.
  void simulate_power_cut_after(long bytes) noexcept { cut_after_ = bytes; }

  const std::string& path() const noexcept { return path_; }

 private:
  std::string path_, tmp_path_, dir_;
  int slots_;
  std::array<Model, kMaxSlots + 1> models_{};
  long cut_after_ = -1;
};

/// Sorted semi-axes of a model: a superquadric's shape regardless of how its axes are named.
Vec3d sorted_axes(const Vec3d& a) noexcept;
/// True when every sorted semi-axis of `a` is within `rel` of the model's.
bool matches(const Model& m, const Vec3d& semi_axes, double rel = 0.25) noexcept;

}  // namespace sqpose::app
