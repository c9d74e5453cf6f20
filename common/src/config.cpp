// The configuration loader: reads the YAML file by the declaration of its
// keys (config_schema.cpp), section by section, and reports the first bad
// key with the file, the key and what was expected.
#include "gaze/config.hpp"

#include "gaze/config_schema.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace gaze {
namespace {

namespace schema = config_schema;

std::string fmt_range(double lo, double hi) {
  std::ostringstream o;
  o << '[' << lo << ", " << hi << ']';
  return o.str();
}

std::string shown(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  return "nothing";
}

// One YAML map, read key by key; remembers what was read so that unknown keys
// (typos) are reported instead of silently ignored.
class Section {
 public:
  Section(YAML::Node node, std::string path, const std::string& file)
      : node_(std::move(node)), path_(std::move(path)), file_(file) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) fail_key("", "expected a map of keys, got " + shown(node_));
  }

  [[noreturn]] void fail_key(const std::string& key, const std::string& what) const {
    throw ConfigError(file_ + ": " + full(key) + ": " + what);
  }

  /// The key's value, Undefined when absent or null; the key is known from now on.
  YAML::Node get(const std::string& key) {
    used_.insert(key);
    if (!node_ || !node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    YAML::Node v = node_[key];
    if (v && v.IsNull()) return YAML::Node(YAML::NodeType::Undefined);
    return v;
  }

  double number(const std::string& key, const YAML::Node& v, double lo, double hi, const std::string& unit) const {
    double x = 0.0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x) || !std::isfinite(x) || x < lo || x > hi) {
      fail_key(key, "expected a number in " + fmt_range(lo, hi) + " " + unit + ", got " + shown(v));
    }
    return x;
  }

  int integer(const std::string& key, const YAML::Node& v, double lo, double hi) const {
    const double x = number(key, v, lo, hi, "(integer)");
    if (x != std::floor(x)) fail_key(key, "expected an integer in " + fmt_range(lo, hi) + ", got " + std::to_string(x));
    return static_cast<int>(x);
  }

  bool boolean(const std::string& key, const YAML::Node& v) const {
    bool b = false;
    if (!v.IsScalar() || !YAML::convert<bool>::decode(v, b)) fail_key(key, "expected true or false, got " + shown(v));
    return b;
  }

  std::string text(const std::string& key, const YAML::Node& v, const std::vector<std::string>& allowed) const {
    if (!v.IsScalar()) fail_key(key, "expected a string, got " + shown(v));
    const std::string s = v.Scalar();
    if (!allowed.empty()) {
      bool ok = false;
      std::string list;
      for (const std::string& a : allowed) {
        ok = ok || a == s;
        list += (list.empty() ? "" : "|") + a;
      }
      if (!ok) fail_key(key, "expected one of " + list + ", got '" + s + "'");
    }
    return s;
  }

  /// A list of numbers in [lo, hi]; size must be `size` if size > 0.
  std::vector<double> numbers(const std::string& key, const YAML::Node& v, double lo, double hi, const std::string& unit,
                              int size) const {
    if (!v.IsSequence()) {
      fail_key(key, "expected a list of numbers in " + fmt_range(lo, hi) + " " + unit + ", got " + shown(v));
    }
    if (size > 0 && static_cast<int>(v.size()) != size) {
      fail_key(key, "expected " + std::to_string(size) + " values, got " + std::to_string(v.size()));
    }
    std::vector<double> out;
    for (size_t i = 0; i < v.size(); ++i) {
      double x = 0.0;
      if (!v[i].IsScalar() || !YAML::convert<double>::decode(v[i], x) || !std::isfinite(x) || x < lo || x > hi) {
        fail_key(key, "element " + std::to_string(i) + ": expected a number in " + fmt_range(lo, hi) + " " + unit +
                          ", got " + shown(v[i]));
      }
      out.push_back(x);
    }
    return out;
  }

  Section child(const std::string& key) { return Section(get(key), full(key), file_); }
  /// Marks a key as known without reading it (read elsewhere).
  void skip(const std::string& key) { used_.insert(key); }

  /// Reports the first key that was never read.
  void finish() const {
    if (!node_ || !node_.IsMap()) return;
    for (const auto& kv : node_) {
      const std::string k = kv.first.as<std::string>();
      if (!used_.count(k)) fail_key(k, "unknown key (check the spelling; see config/gaze.yaml for the keys)");
    }
  }

 private:
  std::string full(const std::string& key) const {
    if (key.empty()) return path_.empty() ? "(top level)" : path_;
    return path_.empty() ? key : path_ + "." + key;
  }

  YAML::Node node_;
  std::string path_;
  const std::string& file_;
  std::set<std::string> used_;
};

/// A present key's value, checked against its declaration.
schema::Value read_value(const Section& sec, const schema::Key& k, const YAML::Node& v, const GazeConfig& c) {
  const schema::Bounds b = schema::bounds_of(k, c);
  schema::Value out;
  switch (k.kind) {
    case schema::Kind::kNumber:
      // kp_max: "1/s (below 0.9/T for a stable discrete loop)"
      out.number = sec.number(k.name, v, b.lo, b.hi, *k.bound_why ? std::string(k.unit) + " (" + k.bound_why + ")" : k.unit);
      break;
    case schema::Kind::kInteger:
      out.number = sec.integer(k.name, v, b.lo, b.hi);
      break;
    case schema::Kind::kBool:
      out.flag = sec.boolean(k.name, v);
      break;
    case schema::Kind::kText:
      out.text = sec.text(k.name, v, k.allowed);
      break;
    case schema::Kind::kList:
      out.list = sec.numbers(k.name, v, b.lo, b.hi, k.unit, k.size == schema::kPerJoint ? c.head->dof() : k.size);
      if (k.size == 0 && static_cast<int>(out.list.size()) > k.max_size) {
        sec.fail_key(k.name, "expected at most " + std::to_string(k.max_size) + " values ([] = " + k.empty_means +
                                 "), got " + std::to_string(out.list.size()));
      }
      break;
  }
  return out;
}

/// One section by its declaration: every key (present, or its default), then
/// the unknown keys, then the rules between its keys.
void read_section(Section& top, const schema::Section& s, GazeConfig& c, const std::string& file,
                  const std::string& base_dir) {
  Section sec = top.child(s.name);
  const schema::Context ctx{c, file, base_dir, s.name};
  for (const schema::Key& k : s.keys) {
    const YAML::Node v = sec.get(k.name);
    if (v) {
      k.set(c, read_value(sec, k, v, c));
    } else if (k.computed_default) {
      k.set(c, k.computed_default(c));
    }
    if (k.then) k.then(ctx);
  }
  sec.finish();
  if (s.check) s.check(ctx);
}

YAML::Node parse_yaml(const std::string& yaml, const std::string& source) {
  try {
    return YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": invalid YAML at line " + std::to_string(e.mark.line + 1) + ", column " +
                      std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
}

/// models: named overlays (section -> key -> value) over the sections; the
/// one named model_variant (if any) is written into root.
void apply_model_variant(YAML::Node& root, const std::string& source, const std::string& model_variant) {
  const YAML::Node models = root.IsMap() ? root["models"] : YAML::Node(YAML::NodeType::Undefined);
  std::string variants;
  if (models && !models.IsNull()) {
    if (!models.IsMap()) throw ConfigError(source + ": models: expected a map of model variants, got " + shown(models));
    for (const auto& v : models) {
      const std::string name = v.first.as<std::string>();
      variants += (variants.empty() ? "" : "|") + name;
      if (!(v.second.IsMap() || v.second.IsNull())) {
        throw ConfigError(source + ": models." + name + ": expected a map of sections, got " + shown(v.second));
      }
      for (const auto& sec : v.second) {
        if (!sec.second.IsMap()) {
          throw ConfigError(source + ": models." + name + "." + sec.first.as<std::string>() +
                            ": expected a map of keys of that section, got " + shown(sec.second));
        }
      }
    }
  }
  if (model_variant.empty()) return;
  if (!models || !models.IsMap() || !models[model_variant]) {
    throw ConfigError(source + ": models." + model_variant + ": no such model variant (expected one of " +
                      (variants.empty() ? std::string("none: the file has no models section") : variants) + ")");
  }
  for (const auto& sec : models[model_variant]) {
    const std::string name = sec.first.as<std::string>();
    if (name == "models") throw ConfigError(source + ": models." + model_variant + ".models: a variant cannot hold variants");
    for (const auto& kv : sec.second) root[name][kv.first.as<std::string>()] = kv.second;
  }
}

}  // namespace

GazeConfig load_config_string(const std::string& yaml, const std::string& source, const std::string& base_dir,
                              const std::string& model_variant) {
  YAML::Node root = parse_yaml(yaml, source);
  apply_model_variant(root, source, model_variant);
  GazeConfig c;
  c.source = source;
  c.model.variant = model_variant;
  Section top(root, "", source);
  top.skip("models");
  for (const schema::Section& s : schema::sections()) read_section(top, s, c, source, base_dir);
  top.finish();
  // Constructing the stages validates the per-joint sizes once more.
  InverseKinematics check(*c.head, c.controller.ik);
  (void)check;
  return c;
}

bool valid_robot_id(const std::string& id) {
  if (id.empty() || id.size() > 31) return false;
  return id.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-") == std::string::npos;
}

GazeConfig load_config(const std::string& path, const std::string& model_variant) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return load_config_string(ss.str(), path, std::filesystem::path(path).parent_path().string(), model_variant);
}

}  // namespace gaze
