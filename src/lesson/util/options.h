// Typed "key = value" options with documentation and range checks. A component's config struct
// binds its fields here once; text from the CLI (--option k=v) or a config file is then applied
// with errors that name the offending key and value.
#pragma once

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace lesson {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class OptionBinder {
 public:
  struct Doc {
    std::string key;
    std::string type;
    std::string current;  // value as text
    std::string doc;
  };

  void add(std::string key, bool* target, std::string doc);
  void add(std::string key, int* target, std::string doc, int low, int high);
  void add(std::string key, double* target, std::string doc, double low, double high);
  // A comma-separated list of integers (TOML arrays arrive flattened this way).
  void add(std::string key, std::vector<int>* target, std::string doc, int low, int high);
  // A 64-bit unsigned integer (seeds).
  void add(std::string key, uint64_t* target, std::string doc);
  // A long integer in [low, high].
  void add(std::string key, long* target, std::string doc, long low, long high);
  // A string restricted to a set of choices.
  void add(std::string key, std::string* target, std::string doc, std::vector<std::string> choices);

  // Applies one assignment; throws ConfigError naming the key (unknown key: lists the valid ones).
  void set(std::string_view key, std::string_view value);
  // Applies "key=value" strings.
  void apply(const std::vector<std::string>& assignments);

  // Keys added from now on get this prefix (e.g. "env." while a component binds its fields).
  void set_prefix(std::string prefix) { prefix_ = std::move(prefix); }

  bool has(std::string_view key) const;
  std::vector<Doc> docs() const;
  std::vector<std::string> keys() const;
  // The keys bound to strings (their values are quoted in TOML).
  std::vector<std::string> string_keys() const;

 private:
  struct Entry {
    std::string key, type, doc;
    std::function<void(std::string_view)> set;
    std::function<std::string()> get;
  };
  const Entry* find(std::string_view key) const;
  std::vector<Entry> entries_;
  std::string prefix_;
};

// Splits "key=value"; throws ConfigError naming the text when there is no '='.
std::pair<std::string, std::string> split_assignment(std::string_view text);

}  // namespace lesson
