// SPDX-License-Identifier: BSD-3-Clause
// A vector with its capacity in the type and its storage inline (after etl::vector and
// pw::Vector). Never allocates. Functions that do not care about the capacity take
// std::span<T> (to read or overwrite) or FixedVectorBase<T>& (to append).
#pragma once

#include <cstddef>
#include <new>
#include <span>
#include <type_traits>

#include "sqpose/core/status.hpp"

namespace sqpose {

/// The capacity-erased part: all logic, no storage.
template <typename T>
class FixedVectorBase {
  static_assert(std::is_trivially_destructible_v<T>, "FixedVector holds trivial types only");

 public:
  FixedVectorBase(const FixedVectorBase&) = delete;
  FixedVectorBase& operator=(const FixedVectorBase&) = delete;

  std::size_t size() const noexcept { return size_; }
  std::size_t capacity() const noexcept { return capacity_; }
  bool empty() const noexcept { return size_ == 0; }
  bool full() const noexcept { return size_ == capacity_; }
  void clear() noexcept { size_ = 0; }

  T* data() noexcept { return data_; }
  const T* data() const noexcept { return data_; }
  T* begin() noexcept { return data_; }
  T* end() noexcept { return data_ + size_; }
  const T* begin() const noexcept { return data_; }
  const T* end() const noexcept { return data_ + size_; }
  T& operator[](std::size_t i) noexcept { return data_[i]; }
  const T& operator[](std::size_t i) const noexcept { return data_[i]; }
  T& back() noexcept { return data_[size_ - 1]; }

  /// Appends, or returns false (and changes nothing) when full.
  [[nodiscard]] bool try_push_back(const T& v) noexcept {
    if (size_ == capacity_) return false;
    new (data_ + size_) T(v);
    ++size_;
    return true;
  }
  /// Appends; a full vector is a bug.
  void push_back(const T& v) noexcept { SQPOSE_ASSERT(try_push_back(v)); }
  /// Sets the size to n (<= capacity); new elements are value-initialised.
  [[nodiscard]] bool resize(std::size_t n) noexcept {
    if (n > capacity_) return false;
    for (std::size_t i = size_; i < n; ++i) new (data_ + i) T();
    size_ = n;
    return true;
  }

  operator std::span<T>() noexcept { return {data_, size_}; }              // NOLINT
  operator std::span<const T>() const noexcept { return {data_, size_}; }  // NOLINT

 protected:
  FixedVectorBase(T* data, std::size_t capacity) noexcept : data_(data), capacity_(capacity) {}
  ~FixedVectorBase() = default;

 private:
  T* data_;
  std::size_t capacity_;
  std::size_t size_ = 0;
};

/// FixedVector<T, N>: up to N elements of T stored inline.
template <typename T, std::size_t N>
class FixedVector final : public FixedVectorBase<T> {
  static_assert(N > 0, "a zero-capacity FixedVector is not useful");

 public:
  FixedVector() noexcept : FixedVectorBase<T>(reinterpret_cast<T*>(buf_), N) {}

 private:
  alignas(T) std::byte buf_[N * sizeof(T)];
};

}  // namespace sqpose
