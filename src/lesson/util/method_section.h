// A method's own section of the run config (e.g. `nor.*`, `hess.*`), defined beside the method's
// code with its keys (bind) and registered with the one method registry (exp/methods.cc). The
// config (hrl::TrainConfig) holds the sections through this interface alone, so the layers
// below the registry know no method's knobs. T::kPrefix names a section type's keys.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "lesson/util/options.h"

namespace lesson {

class MethodSection {
 public:
  virtual ~MethodSection() = default;
  virtual std::unique_ptr<MethodSection> clone() const = 0;
  // Its keys, each under its own prefix (the section sets the binder's prefix itself).
  virtual void bind(OptionBinder& binder) = 0;
};

// How a section is made, by the registry; TrainConfig::bind makes each one it lacks.
struct SectionType {
  std::string_view prefix;
  std::unique_ptr<MethodSection> (*make)();
};

template <class T>
std::unique_ptr<MethodSection> make_section() {
  return std::make_unique<T>();
}
// The registry's entry for a section type T.
template <class T>
constexpr SectionType section_type() {
  return {T::kPrefix, make_section<T>};
}

// The sections of one config, copied deeply with it.
class MethodSections {
 public:
  MethodSections() = default;
  MethodSections(const MethodSections& other) { *this = other; }
  MethodSections& operator=(const MethodSections& other);
  MethodSections(MethodSections&&) = default;
  MethodSections& operator=(MethodSections&&) = default;
  // The section of that prefix; made with `make` where missing.
  MethodSection& get(std::string_view prefix, std::unique_ptr<MethodSection> (*make)());
  const MethodSection* find(std::string_view prefix) const;

  // A section of type T (T::kPrefix): the bound one, or T's defaults where the config was never
  // bound (a config built in code).
  template <class T>
  T& get() {
    return static_cast<T&>(get(T::kPrefix, []() -> std::unique_ptr<MethodSection> { return std::make_unique<T>(); }));
  }
  template <class T>
  const T& find() const {
    static const T defaults;
    const MethodSection* s = find(T::kPrefix);
    return s ? static_cast<const T&>(*s) : defaults;
  }

 private:
  std::vector<std::pair<std::string, std::unique_ptr<MethodSection>>> sections_;
};

}  // namespace lesson
