// TOML config files as flat "section.key" = "value" text, the form OptionBinder::set takes, and
// back, so that a run's resolved config can be saved next to it and loaded again identically.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace lesson::io {

using FlatConfig = std::vector<std::pair<std::string, std::string>>;

// Bounds on what a config may hold, each refused with a ConfigError naming the line: tables
// nested deeper than this (every real config nests two deep), keys longer than this, arrays
// longer than this, files larger than this.
inline constexpr int kMaxTomlDepth = 64;
inline constexpr size_t kMaxTomlKeyLength = 256;
inline constexpr size_t kMaxTomlArray = 4096;
inline constexpr size_t kMaxTomlBytes = 4 << 20;

// Every leaf as ("section.key", text) in document order, nested tables joined with '.':
// booleans "true"/"false", integers in decimal, floats in the shortest text that parses back
// exactly, strings raw (unquoted), dates and times in TOML form, arrays of scalars as their
// elements' texts joined with ','. Throws lesson::ConfigError naming the source, line and
// column on a syntax error or on a value of another kind (an array of tables, say).
FlatConfig flatten_toml_string(std::string_view text, std::string_view source_name);
// The same for a file (its path is the source name); a missing file is a ConfigError too.
FlatConfig flatten_toml_file(const std::filesystem::path& path);

// TOML text with one [section] per key prefix (top-level keys first, then sections in order
// of first appearance). Values of `string_keys` are written as quoted strings, every other
// value bare; a bare value holding a comma (or empty) is written as an array.
// flatten(to_toml(list)) == list whenever the list's top-level keys come first and each
// section's keys are contiguous, as in any file written with [section] headers (sections
// themselves may nest and come in any order). Throws lesson::ConfigError quoting the
// line if the result is not valid TOML (typically a string value missing from string_keys).
std::string to_toml(const FlatConfig& flat, const std::vector<std::string>& string_keys);

}  // namespace lesson::io
