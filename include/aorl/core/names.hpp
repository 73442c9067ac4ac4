#pragma once
// Names of enumerated settings: one parser for every `enum class` that has a to_string().

#include <initializer_list>
#include <string>
#include <string_view>

#include "aorl/core/error.hpp"

namespace aorl {

/// The value among `values` whose to_string() (found beside the enum) is `name`; otherwise throws aorl::Error
/// "unknown <what> '<name>': expected a, b or c", listing the names of `values` in order.
template <typename Enum>
Enum parse_name(std::string_view what, std::string_view name, std::initializer_list<Enum> values) {
  std::string expected;
  std::size_t i = 0;
  for (Enum value : values) {
    const std::string candidate = to_string(value);
    if (name == candidate) return value;
    if (i > 0) expected += i + 1 == values.size() ? " or " : ", ";
    expected += candidate;
    ++i;
  }
  fail("unknown {} '{}': expected {}", what, name, expected);
}

}  // namespace aorl
