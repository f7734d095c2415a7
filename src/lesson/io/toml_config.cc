#include "lesson/io/toml_config.h"
#include "lesson/io/toml_parse.h"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "lesson/io/atomic_file.h"
#include "lesson/util/options.h"

namespace lesson::io {
namespace {

struct Leaf {
  std::string key, text;
  toml::source_position at;
};

// A scalar's text, or nothing for a table or an array.
std::optional<std::string> scalar_text(const toml::node& node) {
  auto streamed = [](const auto& value) {
    std::ostringstream os;
    os << value;
    return os.str();
  };
  switch (node.type()) {
    case toml::node_type::string:
      return node.as_string()->get();
    case toml::node_type::integer:
      return std::to_string(node.as_integer()->get());
    case toml::node_type::floating_point:
      return fmt::format("{}", node.as_floating_point()->get());
    case toml::node_type::boolean:
      return node.as_boolean()->get() ? "true" : "false";
    case toml::node_type::date:
      return streamed(*node.as_date());
    case toml::node_type::time:
      return streamed(*node.as_time());
    case toml::node_type::date_time:
      return streamed(*node.as_date_time());
    default:
      return std::nullopt;
  }
}

void collect(const toml::table& table, const std::string& prefix, std::string_view source,
             std::vector<Leaf>& out, int depth = 1) {
  for (auto&& [key, node] : table) {
    if (key.str().size() > kMaxTomlKeyLength)
      throw ConfigError(fmt::format("{}:{}:{}: a key of {} characters (at most {})", source,
                                    node.source().begin.line, node.source().begin.column, key.str().size(),
                                    kMaxTomlKeyLength));
    std::string name =
        prefix.empty() ? std::string(key.str()) : prefix + "." + std::string(key.str());
    if (const toml::table* sub = node.as_table()) {
      if (depth >= kMaxTomlDepth)
        throw ConfigError(fmt::format("{}:{}:{}: tables nested more than {} deep (at '{}...')", source,
                                      node.source().begin.line, node.source().begin.column, kMaxTomlDepth,
                                      name.substr(0, 60)));
      collect(*sub, name, source, out, depth + 1);
      continue;
    }
    std::optional<std::string> text = scalar_text(node);
    if (const toml::array* array = node.as_array()) {
      if (array->size() > kMaxTomlArray)
        throw ConfigError(fmt::format("{}:{}:{}: '{}' holds {} values (at most {})", source,
                                      node.source().begin.line, node.source().begin.column, name,
                                      array->size(), kMaxTomlArray));
      text.emplace();
      for (size_t i = 0; i < array->size() && text; ++i) {
        std::optional<std::string> element = scalar_text(*array->get(i));
        if (element)
          *text += (i ? "," : "") + *element;
        else
          text.reset();
      }
    }
    if (!text)
      throw ConfigError(
          fmt::format("{}:{}:{}: '{}': arrays of tables or of arrays are not "
                      "supported in configs",
                      source, node.source().begin.line, node.source().begin.column, name));
    out.push_back({std::move(name), std::move(*text), node.source().begin});
  }
}

// Refuses, naming the line, a text whose keys would nest deeper than kMaxTomlDepth tables,
// before toml++ parses it: its parser and its tree's destructor recurse once per level, so 30,000
// levels overflow the stack before any check on the parsed tree could run. A lexical pass that
// counts the levels of table headers, dotted keys, inline tables and arrays, skipping strings
// and comments; it may count a level or two more than the tree has, never fewer.
void check_nesting(std::string_view text, std::string_view source) {
  constexpr int kLimit = kMaxTomlDepth + 1;  // the leaf key's own level on top of its tables
  struct Open {
    char bracket;
    int depth;
  };
  std::vector<Open> open;
  int header = 0, depth = 0;
  bool key = true, line_start = true;
  size_t line = 1;
  auto deeper = [&](int d) {
    if (d > kLimit)
      throw ConfigError(fmt::format("{}:{}: tables nested more than {} deep", source, line, kMaxTomlDepth));
  };
  auto skip_string = [&](size_t& i) {
    const char q = text[i];
    const bool triple = text.substr(i, 3) == std::string(3, q);
    i += triple ? 3 : 1;
    for (; i < text.size(); ++i) {
      if (text[i] == '\n') ++line;
      if (q == '"' && text[i] == '\\') {
        ++i;
        continue;
      }
      if (text[i] == q && (!triple || text.substr(i, 3) == std::string(3, q))) {
        if (triple) i += 2;
        return;
      }
    }
  };
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      if (open.empty()) {
        depth = header;
        key = line_start = true;
      }
      continue;
    }
    if (c == ' ' || c == '\t' || c == '\r') continue;
    if (c == '#') {
      while (i + 1 < text.size() && text[i + 1] != '\n') ++i;
      continue;
    }
    const bool at_start = line_start;
    line_start = false;
    if (c == '"' || c == '\'') {
      skip_string(i);
      continue;
    }
    if (at_start && open.empty() && c == '[') {  // a [table] or [[array of tables]] header
      header = 1;
      for (++i; i < text.size() && text[i] != ']' && text[i] != '\n'; ++i) {
        if (text[i] == '"' || text[i] == '\'')
          skip_string(i);
        else if (text[i] == '.')
          deeper(++header);
      }
      while (i + 1 < text.size() && text[i + 1] == ']') ++i;
      depth = header;
      continue;
    }
    if (key && c == '.') {
      deeper(++depth);
    } else if (key && c == '=') {
      deeper(++depth);
      key = false;
    } else if (!key && c == '{') {
      open.push_back({'{', depth});
      key = true;
    } else if (!key && c == '[') {
      open.push_back({'[', depth});
      deeper(++depth);
    } else if (!open.empty() && c == ',') {
      depth = open.back().depth + (open.back().bracket == '[' ? 1 : 0);
      key = open.back().bracket == '{';
    } else if (!open.empty() && (c == '}' || c == ']')) {
      depth = open.back().depth;
      open.pop_back();
      key = false;
    }
  }
}

// A TOML basic string: quoted, with escapes.
std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
          out += fmt::format("\\u{:04x}", static_cast<int>(c));
        else
          out += c;
    }
  }
  return out + "\"";
}

// A key part as TOML needs it: bare if it can be, else quoted.
std::string toml_key(std::string_view part) {
  bool bare = !part.empty() && std::all_of(part.begin(), part.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
  return bare ? std::string(part) : toml_string(part);
}

std::string toml_dotted(std::string_view dotted) {
  std::string out;
  for (size_t start = 0;;) {
    size_t dot = dotted.find('.', start);
    out += toml_key(dotted.substr(start, dot - start));
    if (dot == std::string_view::npos) return out;
    out += '.';
    start = dot + 1;
  }
}

// A value written unquoted; comma-joined (or empty) text is an array, as flatten made it.
std::string bare_value(const std::string& text) {
  if (!text.empty() && text.find(',') == std::string::npos) return text;
  std::string out = "[";
  for (size_t start = 0; start < text.size();) {
    size_t comma = std::min(text.find(',', start), text.size());
    if (start) out += ", ";
    out += text.substr(start, comma - start);
    start = comma + 1;
  }
  return out + "]";
}

}  // namespace

toml::table parse_toml(std::string_view text, std::string_view source_name) {
  if (text.size() > kMaxTomlBytes)
    throw ConfigError(fmt::format("{}: {} bytes, more than a config may hold ({})", source_name, text.size(),
                                  kMaxTomlBytes));
  check_nesting(text, source_name);
  try {
    return toml::parse(text, source_name);
  } catch (const toml::parse_error& e) {
    throw ConfigError(fmt::format("{}:{}:{}: {}", source_name, e.source().begin.line,
                                  e.source().begin.column, e.description()));
  }
}

toml::table parse_toml_file(const std::filesystem::path& path, std::string_view what) {
  std::string text;
  try {
    text = read_file(path);
  } catch (const std::runtime_error& e) {
    throw ConfigError(fmt::format("{}: {}", what, e.what()));
  }
  return parse_toml(text, path.string());
}

namespace {

FlatConfig flatten_table(const toml::table& root, std::string_view source_name) {
  std::vector<Leaf> leaves;
  collect(root, "", source_name, leaves);
  // toml++ tables iterate in key order; the source positions restore the document's order.
  std::stable_sort(leaves.begin(), leaves.end(), [](const Leaf& a, const Leaf& b) {
    return std::pair(a.at.line, a.at.column) < std::pair(b.at.line, b.at.column);
  });
  FlatConfig flat;
  flat.reserve(leaves.size());
  for (Leaf& leaf : leaves) flat.emplace_back(std::move(leaf.key), std::move(leaf.text));
  return flat;
}

}  // namespace

FlatConfig flatten_toml_string(std::string_view text, std::string_view source_name) {
  return flatten_table(parse_toml(text, source_name), source_name);
}

FlatConfig flatten_toml_file(const std::filesystem::path& path) {
  return flatten_table(parse_toml_file(path, "config file"), path.string());
}

std::string to_toml(const FlatConfig& flat, const std::vector<std::string>& string_keys) {
  const std::set<std::string> quoted(string_keys.begin(), string_keys.end());
  // Section ("" for top level) -> its (key, value) lines, sections in order of first use.
  std::vector<std::string> sections{""};
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> lines;
  for (const auto& [key, value] : flat) {
    size_t dot = key.rfind('.');
    std::string section = dot == std::string::npos ? "" : key.substr(0, dot);
    if (!lines.count(section) && !section.empty()) sections.push_back(section);
    lines[section].emplace_back(key, value);
  }

  std::string out;
  std::vector<std::string> written{""};  // written[n]: line n (1-based), for error messages
  auto emit = [&](std::string line) {
    out += line + "\n";
    written.push_back(std::move(line));
  };
  for (const std::string& section : sections) {
    if (!lines.count(section)) continue;
    if (!section.empty()) {
      if (!out.empty()) emit("");
      emit(fmt::format("[{}]", toml_dotted(section)));
    }
    for (const auto& [key, value] : lines[section]) {
      std::string leaf = section.empty() ? key : key.substr(section.size() + 1);
      std::string text = quoted.count(key) ? toml_string(value) : bare_value(value);
      emit(toml_key(leaf) + " = " + text);
    }
  }

  // Bare values are written as given, so check that the result is TOML at all.
  try {
    (void)toml::parse(out);
  } catch (const toml::parse_error& e) {
    size_t line = e.source().begin.line;
    throw ConfigError(
        fmt::format("cannot write the config as TOML: '{}': {} (a string value "
                    "whose key is missing from string_keys?)",
                    line < written.size() ? written[line] : "", e.description()));
  }
  return out;
}

}  // namespace lesson::io
