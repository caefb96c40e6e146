// Little-endian binary writing and reading for checkpoints; a short or malformed read is an
// InputError naming what was being read.
#pragma once

#include <bleedsim/errors.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <istream>
#include <ostream>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace bleedsim::detail {

// Values and columns are written as they lie in memory, which is the format's byte order only
// on little-endian hosts (x86-64, AArch64: every platform the engine builds for).
static_assert(std::endian::native == std::endian::little, "checkpoints are little-endian");

/// @brief Writes values, strings and vectors of plain values to a binary stream.
class BinaryWriter {
 public:
  explicit BinaryWriter(std::ostream& out) : out_(out) {}
  /// @brief Writes one arithmetic or enum value.
  template <class T>
  void Put(T value) {
    static_assert(std::is_arithmetic_v<T> || std::is_enum_v<T>);
    Bytes(&value, sizeof(T));
  }
  void PutBool(bool value) { Put<std::uint8_t>(value ? 1 : 0); }
  /// @brief A 32-bit length, then the characters.
  void PutString(std::string_view text) {
    Put(static_cast<std::uint32_t>(text.size()));
    Bytes(text.data(), text.size());
  }
  /// @brief A 64-bit count, then the elements' bytes (scalars or fixed-size Eigen vectors).
  template <class T>
  void PutVector(const std::vector<T>& values) {
    Put(static_cast<std::uint64_t>(values.size()));
    Bytes(values.data(), values.size() * sizeof(T));
  }
  void Bytes(const void* data, std::size_t n) {
    out_.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
  }

 private:
  std::ostream& out_;
};

/// @brief Reads what BinaryWriter wrote. Every read names what it reads, for the error of a
/// stream that ends early.
class BinaryReader {
 public:
  explicit BinaryReader(std::istream& in) : in_(in) {}
  template <class T>
  T Get(std::string_view what) {
    static_assert(std::is_arithmetic_v<T> || std::is_enum_v<T>);
    T value{};
    Bytes(&value, sizeof(T), what);
    return value;
  }
  bool GetBool(std::string_view what) {
    const auto b = Get<std::uint8_t>(what);
    if (b > 1) Fail(what, "is not a boolean");
    return b == 1;
  }
  std::string GetString(std::string_view what, std::size_t max_size = 256) {
    const auto n = Get<std::uint32_t>(what);
    if (n > max_size) Fail(what, "is " + std::to_string(n) + " characters long");
    std::string text(n, '\0');
    Bytes(text.data(), n, what);
    return text;
  }
  /// @brief Reads a vector PutVector() wrote.
  template <class T>
  std::vector<T> GetVector(std::string_view what) {
    std::vector<T> values;
    ReadElements(values, Get<std::uint64_t>(what), what);
    return values;
  }
  /// @brief Reads `count` elements into `values`, growing it chunk by chunk, so that a corrupt
  /// count runs into the end of the stream before it allocates much.
  template <class T>
  void ReadElements(std::vector<T>& values, std::uint64_t count, std::string_view what) {
    constexpr std::uint64_t kChunk = (1u << 20) / sizeof(T) + 1;
    values.clear();
    for (std::uint64_t done = 0; done < count;) {
      const std::uint64_t n = std::min(kChunk, count - done);
      values.resize(static_cast<std::size_t>(done + n));
      Bytes(values.data() + done, static_cast<std::size_t>(n) * sizeof(T), what);
      done += n;
    }
  }
  void Bytes(void* data, std::size_t n, std::string_view what) {
    in_.read(static_cast<char*>(data), static_cast<std::streamsize>(n));
    if (static_cast<std::size_t>(in_.gcount()) != n) Fail(what, "is cut short: the stream ends");
  }
  [[noreturn]] static void Fail(std::string_view what, const std::string& why) {
    throw InputError("checkpoint: " + std::string(what) + " " + why);
  }

 private:
  std::istream& in_;
};

}  // namespace bleedsim::detail
