// A checkpoint container: named byte blobs with typed helpers, saved atomically to a single
// file guarded by a CRC-32 so that a torn or corrupted checkpoint is refused instead of
// silently resuming from garbage.
//
// File format (little-endian, the only byte order this code supports):
//   "LESSONCK"  u32 version (1)  u64 entry count
//   per entry:  u32 key length, key bytes, u64 blob length, blob bytes   (sorted by key)
//   u32 CRC-32 (zlib polynomial) of everything before it
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace lesson::io {

static_assert(std::endian::native == std::endian::little,
              "checkpoints store numbers in native byte order, assumed little-endian");

// CRC-32 as zlib's crc32(): pass the previous result to continue a running checksum,
// 0 to start one.
uint32_t crc32(const void* data, size_t n, uint32_t crc = 0);

template <class T>
concept Arithmetic = std::is_arithmetic_v<T>;

class Archive {
 public:
  // Raw blobs. put_raw creates or replaces `key` with a blob of `size` bytes (zero-filled)
  // and returns it to be filled in place, so large buffers are never copied twice.
  std::vector<char>& put_raw(const std::string& key, size_t size);
  const std::vector<char>& raw(const std::string& key) const;
  bool has(const std::string& key) const { return entries_.count(key) != 0; }
  std::vector<std::string> keys() const;  // sorted
  size_t size() const { return entries_.size(); }

  // Arrays of numbers.
  void put_floats(const std::string& key, const float* v, size_t n) { put_array(key, v, n); }
  void put_doubles(const std::string& key, const double* v, size_t n) { put_array(key, v, n); }
  void put_i64s(const std::string& key, const int64_t* v, size_t n) { put_array(key, v, n); }
  void put_u64s(const std::string& key, const uint64_t* v, size_t n) { put_array(key, v, n); }
  // Fill `out` with exactly `n` values; throw naming the key if it is missing or holds a
  // different number of bytes.
  void get_floats(const std::string& key, float* out, size_t n) const { get_array(key, out, n); }
  void get_doubles(const std::string& key, double* out, size_t n) const { get_array(key, out, n); }
  void get_i64s(const std::string& key, int64_t* out, size_t n) const { get_array(key, out, n); }
  void get_u64s(const std::string& key, uint64_t* out, size_t n) const { get_array(key, out, n); }
  // The whole array, however long (throws if the blob is not a whole number of values).
  std::vector<float> floats(const std::string& key) const { return vector_of<float>(key); }
  std::vector<double> doubles(const std::string& key) const { return vector_of<double>(key); }
  std::vector<int64_t> i64s(const std::string& key) const { return vector_of<int64_t>(key); }
  std::vector<uint64_t> u64s(const std::string& key) const { return vector_of<uint64_t>(key); }

  void put_string(const std::string& key, std::string_view s) {
    put_array(key, s.data(), s.size());
  }
  std::string string(const std::string& key) const;

  template <Arithmetic T>
  void put_scalar(const std::string& key, T v) {
    put_array(key, &v, 1);
  }
  template <Arithmetic T>
  T scalar(const std::string& key) const {
    T v{};
    get_array(key, &v, 1);
    return v;
  }

  // Atomic (write_file_atomic). Throws std::runtime_error naming the file.
  void save(const std::filesystem::path& path) const;
  // Validates magic, version, every length and the CRC; throws std::runtime_error naming the
  // file on any corruption or truncation.
  static Archive load(const std::filesystem::path& path);

 private:
  template <class T>
  void put_array(const std::string& key, const T* v, size_t n) {
    std::vector<char>& blob = put_raw(key, n * sizeof(T));
    if (n) std::memcpy(blob.data(), v, blob.size());
  }
  template <class T>
  void get_array(const std::string& key, T* out, size_t n) const {
    const std::vector<char>& blob = raw(key);
    if (blob.size() != n * sizeof(T)) size_mismatch(key, blob.size(), n, sizeof(T));
    if (n) std::memcpy(out, blob.data(), blob.size());
  }
  template <class T>
  std::vector<T> vector_of(const std::string& key) const {
    const std::vector<char>& blob = raw(key);
    if (blob.size() % sizeof(T) != 0) size_mismatch(key, blob.size(), 0, sizeof(T));
    std::vector<T> out(blob.size() / sizeof(T));
    get_array(key, out.data(), out.size());
    return out;
  }
  // Throws the error for a blob of `bytes` bytes read as `n` values of `value_size` bytes
  // (n == 0: as any whole number of them).
  [[noreturn]] void size_mismatch(const std::string& key, size_t bytes, size_t n,
                                  size_t value_size) const;

  std::map<std::string, std::vector<char>> entries_;
  std::string source_;  // the file it was loaded from, for error messages; empty if built
};

}  // namespace lesson::io
