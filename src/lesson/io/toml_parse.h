// TOML parsed with toml++ behind the guards every reader of TOML here needs: a size limit and a
// nesting limit checked before the parser runs (toml++ recurses once per level). For readers
// that need the tree itself (a sweep's plan file); configs go through toml_config.h's flat form.
// Includes toml++: keep it out of headers.
#pragma once

#include <toml++/toml.h>

#include <filesystem>
#include <string_view>

#include "lesson/io/toml_config.h"  // the limits

namespace lesson::io {

// Refuses a text over kMaxTomlBytes or nesting deeper than kMaxTomlDepth, then parses it; every
// failure is a lesson::ConfigError naming the source (and line and column of a syntax error).
toml::table parse_toml(std::string_view text, std::string_view source_name);
// The same for a file; one that cannot be read is a ConfigError beginning with `what` ("plan file").
toml::table parse_toml_file(const std::filesystem::path& path, std::string_view what);

}  // namespace lesson::io
