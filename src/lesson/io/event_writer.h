// TensorBoard event files: TFRecord framing (length, masked CRC-32C of the length, payload,
// masked CRC-32C of the payload) around protobuf-encoded Event messages holding scalars.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace lesson::io {

// CRC-32C (Castagnoli), with the SSE4.2 crc32 instruction where the CPU has it.
uint32_t crc32c(const void* data, size_t n);
// TFRecord's masking of a CRC stored next to the data it covers.
inline uint32_t mask_crc(uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xa282ead8u; }

class EventWriter {
 public:
  // Opens a new events.out.tfevents.<time>.<host> file in dir (a resumed run adds a file).
  explicit EventWriter(const std::filesystem::path& dir);
  ~EventWriter();
  EventWriter(const EventWriter&) = delete;
  EventWriter& operator=(const EventWriter&) = delete;

  void add_scalar(const std::string& tag, double value, int64_t step);
  void flush();
  const std::filesystem::path& path() const { return path_; }

 private:
  void write_record(std::string_view payload);
  std::filesystem::path path_;
  std::FILE* file_ = nullptr;
};

struct ScalarEvent {
  int64_t step;
  std::string tag;
  float value;
};
// Reads an event file back, checking every record's CRCs; throws naming the file on damage.
std::vector<ScalarEvent> read_scalar_events(const std::filesystem::path& path);

// The run directory's event files, oldest first (their names start with the creation time).
std::vector<std::filesystem::path> event_files(const std::filesystem::path& dir);

// For a resume from the checkpoint at `max_step`: atomically rewrites the file without the
// scalars logged past that step (they are logged again) and without a damaged or torn tail (a
// record cut by a crash mid-write). Returns the number of records dropped; 0 leaves the file
// untouched.
size_t truncate_events(const std::filesystem::path& path, int64_t max_step);

}  // namespace lesson::io
