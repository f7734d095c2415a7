// Whole-file reads and crash-safe whole-file writes: a reader sees either the old file or the
// complete new one, never a partly written file (checkpoints, configs, rewritten CSVs).
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace lesson::io {

// Writes `bytes` to "<path>.tmp.<pid>" in the same directory, fsyncs it, then renames it over
// `path`. Throws std::runtime_error naming `path` on any failure (the temporary is removed).
void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

// The same for a file made of several pieces written back to back, so that large blobs
// (checkpoints) are written where they lie instead of being copied into one buffer first.
void write_file_atomic(const std::filesystem::path& path,
                       const std::vector<std::string_view>& pieces);

// The whole file's bytes. Throws std::runtime_error naming `path` if it cannot be read.
std::string read_file(const std::filesystem::path& path);

}  // namespace lesson::io
