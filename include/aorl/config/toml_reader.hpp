#pragma once
// The reader side of a key list: a visitor that takes each key from a TOML table with its type and range checked and
// every key it was not asked for refused. The scenario keys (config::Scenario) and the bench's (lab::BenchParams) are
// read by it; each error names the source, the key's full path and the value.

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include "aorl/core/error.hpp"

namespace aorl::config {

/// The value of a `key=value` override (`--set`, `--rdpg`) as the node "v" of a table: a TOML value (number,
/// boolean, array, quoted string), else the bare word as a string.
inline toml::table parse_override_value(const std::string& text) {
  try {
    return toml::parse("v = " + text);
  } catch (const toml::parse_error&) {
    return toml::table{{"v", text}};
  }
}

class TomlReader {
 public:
  /// `root` may be null (an absent table: every key keeps its default). `prefix` is the root's path ("" for a whole
  /// file), `keys_hint` the command that lists the keys, shown with an unknown key.
  TomlReader(const toml::table* root, std::string source, std::string prefix, std::string keys_hint)
      : source_(std::move(source)), keys_hint_(std::move(keys_hint)) {
    stack_.push_back({root, std::move(prefix), {}});
  }

  void number(const char* key, double& value, double lo, double hi, const char*) {
    const toml::node* node = find(key);
    if (!node) return;
    if (auto f = node->value_exact<double>()) {
      value = *f;
    } else if (auto i = node->value_exact<std::int64_t>()) {
      value = static_cast<double>(*i);
    } else {
      fail_key(key, node, "a number");
    }
    if (!std::isfinite(value) || value < lo || value > hi) {
      fail("{}: key '{}' = {} is out of range [{}, {}]", source_, path(key), value, lo, hi);
    }
  }

  void optional_number(const char* key, std::optional<double>& value, double lo, double hi, const char* doc) {
    if (!find(key)) return;
    double x = 0.0;
    number(key, x, lo, hi, doc);
    value = x;
  }

  void integer(const char* key, int& value, int lo, int hi, const char*) {
    const toml::node* node = find(key);
    if (!node) return;
    auto i = node->value_exact<std::int64_t>();
    if (!i) fail_key(key, node, "an integer");
    if (*i < lo || *i > hi) fail("{}: key '{}' = {} is out of range [{}, {}]", source_, path(key), *i, lo, hi);
    value = static_cast<int>(*i);
  }

  /// A string, one of `allowed` unless it is empty.
  void text(const char* key, std::string& value, std::initializer_list<const char*> allowed, const char*) {
    const toml::node* node = find(key);
    if (!node) return;
    auto s = node->value_exact<std::string>();
    if (!s) fail_key(key, node, "a string");
    if (allowed.size() > 0) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || *s == a;
      if (!ok) {
        fail("{}: key '{}' = \"{}\" is not one of {}", source_, path(key), *s,
             fmt::join(allowed.begin(), allowed.end(), ", "));
      }
    }
    value = *s;
  }
  void text(const char* key, std::string& value, const char* doc) { text(key, value, {}, doc); }

  void flag(const char* key, bool& value, const char*) {
    const toml::node* node = find(key);
    if (!node) return;
    auto b = node->value_exact<bool>();
    if (!b) fail_key(key, node, "a boolean");
    value = *b;
  }

  template <typename F>
  void table(const char* key, F&& body) {
    const toml::node* node = find(key);
    const toml::table* sub = nullptr;
    if (node) {
      sub = node->as_table();
      if (!sub) fail_key(key, node, "a table");
    }
    enter(sub, key);
    body();
    leave();
  }

  template <typename T, typename F>
  void optional_table(const char* key, std::optional<T>& value, F&& body) {
    const toml::node* node = find(key);
    if (!node) return;
    if (!node->as_table()) fail_key(key, node, "a table");
    value.emplace();
    table(key, [&] { body(*value); });
  }

  template <typename T, typename F>
  void table_array(const char* key, std::vector<T>& value, F&& body) {
    const toml::node* node = find(key);
    if (!node) return;
    const toml::array* array = node->as_array();
    if (!array) fail_key(key, node, "an array of tables ([[...]])");
    value.clear();
    for (std::size_t i = 0; i < array->size(); ++i) {
      const toml::table* sub = (*array)[i].as_table();
      const std::string item = fmt::format("{}.{}", key, i);
      if (!sub) fail("{}: key '{}' must be a table", source_, path(item.c_str()));
      value.emplace_back();
      enter(sub, item);
      body(value.back());
      leave();
    }
  }

  /// Checks that every key of the root table was read, but those in `skip` (tables that other readers take).
  void finish(const std::set<std::string>& skip = {}) const {
    const Level& level = stack_.front();
    if (level.table) check_unknown(level, &skip);
  }

 protected:
  const toml::node* find(const char* key) {
    Level& level = stack_.back();
    level.seen.insert(key);
    return level.table ? level.table->get(key) : nullptr;
  }

  std::string path(const char* key) const {
    const std::string& prefix = stack_.back().prefix;
    return prefix.empty() ? std::string(key) : prefix + "." + key;
  }

  [[noreturn]] void fail_key(const char* key, const toml::node* node, const char* expected) const {
    std::ostringstream shown;
    node->visit([&](const auto& value) { shown << value; });
    fail("{}: key '{}' must be {}, got {}", source_, path(key), expected, shown.str());
  }

  const std::string& source() const { return source_; }

 private:
  struct Level {
    const toml::table* table;  // null: the table is absent, every key takes its default
    std::string prefix;
    std::set<std::string> seen;
  };

  void enter(const toml::table* table, const std::string& key) { stack_.push_back({table, path(key.c_str()), {}}); }

  void leave() {
    if (stack_.back().table) check_unknown(stack_.back(), nullptr);
    stack_.pop_back();
  }

  void check_unknown(const Level& level, const std::set<std::string>* skip) const {
    for (const auto& [key, node] : *level.table) {
      const std::string name(key.str());
      if (level.seen.count(name) || (skip && skip->count(name))) continue;
      const std::string full = level.prefix.empty() ? name : level.prefix + "." + name;
      fail("{}: unknown key '{}' (run `{}` for the list)", source_, full, keys_hint_);
    }
  }

  std::string source_, keys_hint_;
  std::vector<Level> stack_;
};

}  // namespace aorl::config
