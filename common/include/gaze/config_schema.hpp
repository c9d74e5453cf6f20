#pragma once
/// The configuration's keys, declared once: per section, each key's name,
/// type, range, unit, meaning and the field of GazeConfig it sets (its
/// default is that field's value in a default-constructed GazeConfig, unless
/// the key computes one). load_config reads the file by this declaration,
/// and docs/CONFIG.md's key tables are generated from it
/// (scripts/config-doc.sh; a CTest test fails when they differ).
#include "gaze/config.hpp"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace gaze::config_schema {

enum class Kind : uint8_t {
  kNumber,   ///< a finite number in [lo, hi]
  kInteger,  ///< a whole number in [lo, hi]
  kBool,     ///< true or false
  kText,     ///< a string; one of `allowed` when that is not empty
  kList,     ///< a list of numbers, each in [lo, hi]
};

/// A key's value; the field of its kind is the one used.
struct Value {
  double number = 0.0;       ///< kNumber, kInteger
  bool flag = false;         ///< kBool
  std::string text;          ///< kText
  std::vector<double> list;  ///< kList
};

struct Bounds {
  double lo = 0.0, hi = 0.0;
};

/// What a key's or a section's hook sees while a file is read.
struct Context {
  GazeConfig& config;           ///< being filled, in the order of sections()
  const std::string& file;      ///< names the file in messages
  const std::string& base_dir;  ///< the file's folder (relative paths in it)
  const char* section;
  /// Throws ConfigError("FILE: SECTION.KEY: WHAT").
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
};

/// Key::size of a list with one value per joint of the head model.
inline constexpr int kPerJoint = -1;

struct Key {
  const char* name = "";
  Kind kind = Kind::kNumber;
  /// kNumber, kInteger, kList (each value): the inclusive range (with `bounds`:
  /// the one at the default configuration, for reference).
  double lo = 0.0, hi = 0.0;
  const char* unit = "";            ///< of the number(s), as messages and docs give it ("(-)": none)
  const char* doc = "";             ///< what the key means (Markdown)
  int size = 0;                     ///< kList: the count, kPerJoint, or 0: 0 to max_size values
  int max_size = 0;                 ///< kList with size 0
  const char* empty_means = "";     ///< kList with size 0: what [] means
  std::vector<std::string> allowed; ///< kText: the values accepted (empty: any)
  const char* bound_why = "";       ///< kNumber: said after the unit in the range message
  const char* range_doc = "";       ///< docs: replaces the generated range cell
  const char* range_rule = "";      ///< docs: appended to the range cell (a rule between keys)
  const char* default_doc = "";     ///< docs: replaces the default cell (a computed default)

  std::function<Value(const GazeConfig&)> get;         ///< the field's value
  std::function<void(GazeConfig&, const Value&)> set;  ///< sets the field (the value is valid)
  /// The range in force when it depends on keys read before (T, the image
  /// size); empty: [lo, hi].
  std::function<Bounds(const GazeConfig&)> bounds;
  /// A default computed from keys read before; empty: the field keeps its value.
  std::function<Value(const GazeConfig&)> computed_default;
  /// Runs once the key is read (present or not): its own checks, fields derived from it.
  std::function<void(const Context&)> then;

  Key& range_is(const char* text) { range_doc = text; return *this; }
  Key& rule(const char* text) { range_rule = text; return *this; }
  Key& default_is(const char* text) { default_doc = text; return *this; }
  Key& why(const char* text) { bound_why = text; return *this; }
  Key& bounded(std::function<Bounds(const GazeConfig&)> f) { bounds = std::move(f); return *this; }
  Key& defaults(std::function<Value(const GazeConfig&)> f) { computed_default = std::move(f); return *this; }
  Key& after(std::function<void(const Context&)> f) { then = std::move(f); return *this; }
};

struct Section {
  const char* name = "";
  std::vector<Key> keys;
  /// Rules between the section's keys (and those of sections before it),
  /// checked after the section is read; may set derived fields.
  std::function<void(const Context&)> check;
};

/// Every section of the file (but `models`, the overlays), in the order the
/// loader reads them: a key's hooks see the keys before it.
const std::vector<Section>& sections();

/// The key's range in a configuration (Key::bounds, or [lo, hi]).
Bounds bounds_of(const Key& key, const GazeConfig& config);

}  // namespace gaze::config_schema
