#include "lesson/util/method_section.h"

namespace lesson {

MethodSections& MethodSections::operator=(const MethodSections& other) {
  if (this == &other) return *this;
  sections_.clear();
  for (const auto& [prefix, section] : other.sections_) sections_.emplace_back(prefix, section->clone());
  return *this;
}

MethodSection& MethodSections::get(std::string_view prefix, std::unique_ptr<MethodSection> (*make)()) {
  for (auto& [p, section] : sections_)
    if (p == prefix) return *section;
  sections_.emplace_back(std::string(prefix), make());
  return *sections_.back().second;
}

const MethodSection* MethodSections::find(std::string_view prefix) const {
  for (const auto& [p, section] : sections_)
    if (p == prefix) return section.get();
  return nullptr;
}

}  // namespace lesson
