#include "lesson/util/options.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>

namespace lesson {
namespace {

std::string join(const std::vector<std::string>& items, std::string_view sep) {
  std::string out;
  for (size_t i = 0; i < items.size(); ++i) {
    if (i) out += sep;
    out += items[i];
  }
  return out;
}

std::string format_double(double v) { return fmt::format("{}", v); }

// Levenshtein distance (insertions, deletions and substitutions cost 1).
size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// What an unknown-key error offers: every key when there are few, else the nearest few (a key
// that contains the typed one, or the reverse, counts as nearest).
std::string suggestions(std::string_view key, std::vector<std::string> keys) {
  constexpr size_t kAll = 12, kNearest = 5;
  if (keys.size() <= kAll) return "valid options: " + join(keys, ", ");
  auto distance = [key](const std::string& k) {
    return k.find(key) != std::string::npos || key.find(k) != std::string_view::npos ? 0 : edit_distance(key, k);
  };
  std::stable_sort(keys.begin(), keys.end(),
                   [&](const std::string& a, const std::string& b) { return distance(a) < distance(b); });
  const size_t total = keys.size();
  keys.resize(kNearest);
  return fmt::format("the nearest of the {} valid options: {}", total, join(keys, ", "));
}

// Parses a whole integer and checks its range; errors name the option.
template <class T>
T parse_integer(const std::string& key, std::string_view v, T low, T high) {
  T parsed = 0;
  auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), parsed);
  if (v.empty() || ec != std::errc() || ptr != v.data() + v.size())
    throw ConfigError(fmt::format("option '{}': expected an integer, got '{}'", key, v));
  if (parsed < low || parsed > high)
    throw ConfigError(fmt::format("option '{}': {} is outside [{}, {}]", key, parsed, low, high));
  return parsed;
}

}  // namespace

void OptionBinder::add(std::string key, bool* target, std::string doc) {
  key = prefix_ + key;
  std::string k = key;
  entries_.push_back({std::move(key), "bool", std::move(doc),
                      [target, k](std::string_view v) {
                        if (v == "true" || v == "1") *target = true;
                        else if (v == "false" || v == "0") *target = false;
                        else
                          throw ConfigError(fmt::format(
                              "option '{}': expected true or false, got '{}'", k, v));
                      },
                      [target] { return std::string(*target ? "true" : "false"); }});
}

void OptionBinder::add(std::string key, int* target, std::string doc, int low, int high) {
  key = prefix_ + key;
  std::string k = key;
  entries_.push_back({std::move(key), "int", std::move(doc),
                      [target, k, low, high](std::string_view v) {
                        *target = parse_integer<int>(k, v, low, high);
                      },
                      [target] { return std::to_string(*target); }});
}

void OptionBinder::add(std::string key, double* target, std::string doc, double low,
                       double high) {
  key = prefix_ + key;
  std::string k = key;
  entries_.push_back({std::move(key), "float", std::move(doc),
                      [target, k, low, high](std::string_view v) {
                        double parsed = 0;
                        auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), parsed);
                        if (ec != std::errc() || ptr != v.data() + v.size() ||
                            !std::isfinite(parsed))
                          throw ConfigError(
                              fmt::format("option '{}': expected a number, got '{}'", k, v));
                        if (parsed < low || parsed > high)
                          throw ConfigError(fmt::format("option '{}': {} is outside [{}, {}]", k,
                                                        parsed, low, high));
                        *target = parsed;
                      },
                      [target] { return format_double(*target); }});
}

void OptionBinder::add(std::string key, std::vector<int>* target, std::string doc, int low,
                       int high) {
  key = prefix_ + key;
  std::string k = key;
  entries_.push_back({std::move(key), "int list", std::move(doc),
                      [target, k, low, high](std::string_view v) {
                        std::vector<int> parsed;
                        size_t start = 0;
                        while (start <= v.size()) {
                          size_t end = v.find(',', start);
                          if (end == std::string_view::npos) end = v.size();
                          std::string_view item = v.substr(start, end - start);
                          while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
                          while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
                          parsed.push_back(parse_integer<int>(k, item, low, high));
                          start = end + 1;
                        }
                        *target = std::move(parsed);
                      },
                      [target] {
                        std::string out;
                        for (size_t i = 0; i < target->size(); ++i)
                          out += (i ? "," : "") + std::to_string((*target)[i]);
                        return out;
                      }});
}

void OptionBinder::add(std::string key, uint64_t* target, std::string doc) {
  key = prefix_ + key;
  std::string k = key;
  entries_.push_back({std::move(key), "uint", std::move(doc),
                      [target, k](std::string_view v) {
                        uint64_t parsed = 0;
                        auto [ptr, ec] = std::from_chars(v.data(), v.data() + v.size(), parsed);
                        if (ec != std::errc() || ptr != v.data() + v.size())
                          throw ConfigError(fmt::format(
                              "option '{}': expected a non-negative integer, got '{}'", k, v));
                        *target = parsed;
                      },
                      [target] { return std::to_string(*target); }});
}

void OptionBinder::add(std::string key, long* target, std::string doc, long low, long high) {
  key = prefix_ + key;
  std::string k = key;
  entries_.push_back({std::move(key), "int", std::move(doc),
                      [target, k, low, high](std::string_view v) {
                        *target = parse_integer<long>(k, v, low, high);
                      },
                      [target] { return std::to_string(*target); }});
}

void OptionBinder::add(std::string key, std::string* target, std::string doc,
                       std::vector<std::string> choices) {
  key = prefix_ + key;
  std::string k = key;
  std::string type = "one of " + join(choices, "|");
  entries_.push_back({std::move(key), std::move(type), std::move(doc),
                      [target, k, choices](std::string_view v) {
                        for (const auto& c : choices)
                          if (c == v) {
                            *target = c;
                            return;
                          }
                        throw ConfigError(fmt::format("option '{}': '{}' is not one of: {}", k, v,
                                                      join(choices, ", ")));
                      },
                      [target] { return *target; }});
}

const OptionBinder::Entry* OptionBinder::find(std::string_view key) const {
  for (const auto& e : entries_)
    if (e.key == key) return &e;
  return nullptr;
}

bool OptionBinder::has(std::string_view key) const { return find(key) != nullptr; }

void OptionBinder::set(std::string_view key, std::string_view value) {
  const Entry* e = find(key);
  if (!e)
    throw ConfigError(
        fmt::format("unknown option '{}'; {}", key, suggestions(key, keys())));
  e->set(value);
}

void OptionBinder::apply(const std::vector<std::string>& assignments) {
  for (const auto& a : assignments) {
    auto [k, v] = split_assignment(a);
    set(k, v);
  }
}

std::vector<OptionBinder::Doc> OptionBinder::docs() const {
  std::vector<Doc> out;
  for (const auto& e : entries_) out.push_back({e.key, e.type, e.get(), e.doc});
  return out;
}

std::vector<std::string> OptionBinder::string_keys() const {
  std::vector<std::string> out;
  for (const Entry& e : entries_)
    if (e.type.starts_with("one of ")) out.push_back(e.key);
  return out;
}

std::vector<std::string> OptionBinder::keys() const {
  std::vector<std::string> out;
  for (const auto& e : entries_) out.push_back(e.key);
  return out;
}

std::pair<std::string, std::string> split_assignment(std::string_view text) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos || eq == 0)
    throw ConfigError(fmt::format("expected key=value, got '{}'", text));
  return {std::string(text.substr(0, eq)), std::string(text.substr(eq + 1))};
}

}  // namespace lesson
