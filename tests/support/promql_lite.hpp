#pragma once
// The few PromQL forms the shipped alert rules and dashboard use, evaluated
// over a series of scrapes of gaze_monitor's /metrics (no Prometheus server:
// promtool is not a dependency, docs/RECORDING.md). Enough to tell whether an
// alert would have fired on a recorded run:
//   NAME{label="v",label=~"a|b",label!="v"}      an instant vector
//   increase(SELECTOR[30s|1m|5m])                   last - first sample in the window (no extrapolation)
//   sum|max|min [by (l1, l2)] (EXPR)                aggregation
//   EXPR > | < | >= | <= | == | != NUMBER           a filter, as Prometheus compares
// Anything else throws std::runtime_error (a rule of another form must be
// taught here, not silently passed). NaN compares false (no alert), as in Prometheus.
#include <cmath>
#include <cstddef>
#include <map>
#include <regex>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze::testing::promql {

using Labels = std::map<std::string, std::string>;
struct Series {
  std::string name;
  Labels labels;
  bool operator<(const Series& o) const { return name != o.name ? name < o.name : labels < o.labels; }
};
/// One scrape: every sample of the text exposition format at time t_s.
struct Scrape {
  double t_s = 0.0;
  std::map<Series, double> samples;
};
using Vector = std::map<Labels, double>;  ///< an instant vector (names dropped after functions and aggregations)

/// Parses Prometheus' text exposition format (comments skipped).
inline Scrape parse_exposition(const std::string& body, double t_s) {
  Scrape s;
  s.t_s = t_s;
  static const std::regex line(R"(^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{([^}]*)\})?\s+(\S+))");
  static const std::regex label(R"re(([a-zA-Z_][a-zA-Z0-9_]*)="((?:[^"\\]|\\.)*)")re");
  size_t start = 0;
  while (start < body.size()) {
    size_t end = body.find('\n', start);
    if (end == std::string::npos) end = body.size();
    const std::string l = body.substr(start, end - start);
    start = end + 1;
    std::smatch m;
    if (l.empty() || l[0] == '#' || !std::regex_search(l, m, line)) continue;
    Series k;
    k.name = m[1].str();
    const std::string ls = m[3].str();
    for (auto it = std::sregex_iterator(ls.begin(), ls.end(), label); it != std::sregex_iterator(); ++it) {
      k.labels[(*it)[1].str()] = (*it)[2].str();
    }
    const std::string v = m[4].str();
    s.samples[k] = v == "NaN" ? std::nan("") : v == "+Inf" ? INFINITY : v == "-Inf" ? -INFINITY : std::stod(v);
  }
  return s;
}

class Evaluator {
 public:
  explicit Evaluator(const std::vector<Scrape>& scrapes) : scrapes_(scrapes) {}

  /// The expression at scrape index `at`.
  Vector eval(const std::string& expr, size_t at) const {
    src_ = expr;
    pos_ = 0;
    at_ = at;
    Vector v = expression();
    skip();
    if (pos_ != src_.size()) fail("unexpected text");
    return v;
  }

  /// Whether an alert with this expression and `for` duration [s] would
  /// have fired at some scrape: a series present in every scrape over at
  /// least for_s (from its first appearance; for_s 0: present once).
  /// `fired_at` gets the first such scrape time and the series' labels.
  bool fires(const std::string& expr, double for_s, double* fired_at = nullptr, Labels* which = nullptr) const {
    std::map<Labels, double> since;  // series -> time it became active
    for (size_t i = 0; i < scrapes_.size(); ++i) {
      const Vector v = eval(expr, i);
      for (auto it = since.begin(); it != since.end();) it = v.count(it->first) ? std::next(it) : since.erase(it);
      for (const auto& [l, value] : v) {
        (void)value;
        since.emplace(l, scrapes_[i].t_s);
        if (scrapes_[i].t_s - since[l] >= for_s) {
          if (fired_at) *fired_at = scrapes_[i].t_s;
          if (which) *which = l;
          return true;
        }
      }
    }
    return false;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw std::runtime_error("promql_lite: " + why + " at " + std::to_string(pos_) + " in '" + src_ + "'");
  }
  void skip() const {
    while (pos_ < src_.size() && std::isspace(static_cast<unsigned char>(src_[pos_]))) ++pos_;
  }
  bool eat(const std::string& s) const {
    skip();
    if (src_.compare(pos_, s.size(), s) != 0) return false;
    pos_ += s.size();
    return true;
  }
  void expect(const std::string& s) const {
    if (!eat(s)) fail("expected '" + s + "'");
  }
  std::string ident() const {
    skip();
    const size_t b = pos_;
    while (pos_ < src_.size() && (std::isalnum(static_cast<unsigned char>(src_[pos_])) || src_[pos_] == '_' || src_[pos_] == ':')) ++pos_;
    if (b == pos_) fail("expected a name");
    return src_.substr(b, pos_ - b);
  }
  double number() const {
    skip();
    size_t used = 0;
    const double v = std::stod(src_.substr(pos_), &used);
    pos_ += used;
    return v;
  }

  Vector expression() const {
    Vector v = operand();
    skip();
    for (const char* op : {">=", "<=", "==", "!=", ">", "<"}) {
      if (!eat(op)) continue;
      const double x = number();
      const std::string o = op;
      Vector out;
      for (const auto& [l, y] : v) {
        const bool keep = o == ">" ? y > x : o == "<" ? y < x : o == ">=" ? y >= x : o == "<=" ? y <= x : o == "==" ? y == x : y != x;
        if (keep) out[l] = y;
      }
      return out;
    }
    return v;
  }

  Vector operand() const {
    skip();
    const size_t save = pos_;
    const std::string name = ident();
    if (name == "sum" || name == "max" || name == "min") return aggregate(name);
    if (name == "increase") {
      expect("(");
      const std::string metric = ident();
      const auto matchers = label_matchers();
      expect("[");
      const double range_s = duration();
      expect("]");
      expect(")");
      return increase(metric, matchers, range_s);
    }
    pos_ = save;
    const std::string metric = ident();
    return select(metric, label_matchers(), at_);
  }

  Vector aggregate(const std::string& op) const {
    std::vector<std::string> by;
    if (eat("by")) {
      expect("(");
      while (!eat(")")) {
        by.push_back(ident());
        eat(",");
      }
    }
    expect("(");
    const Vector in = expression();
    expect(")");
    Vector out;
    for (const auto& [l, y] : in) {
      Labels key;
      for (const std::string& b : by) {
        if (auto it = l.find(b); it != l.end()) key[b] = it->second;
      }
      auto [it, fresh] = out.emplace(key, y);
      if (fresh) continue;
      if (op == "sum") it->second += y;
      else if (op == "max") it->second = std::isnan(it->second) || y > it->second ? y : it->second;
      else it->second = std::isnan(it->second) || y < it->second ? y : it->second;
    }
    return out;
  }

  struct Matcher {
    std::string label, op, value;
  };
  std::vector<Matcher> label_matchers() const {
    std::vector<Matcher> m;
    if (!eat("{")) return m;
    while (!eat("}")) {
      Matcher x;
      x.label = ident();
      skip();
      for (const char* op : {"=~", "!~", "!=", "="}) {
        if (eat(op)) {
          x.op = op;
          break;
        }
      }
      if (x.op.empty()) fail("expected a label matcher");
      expect("\"");
      const size_t b = pos_;
      while (pos_ < src_.size() && src_[pos_] != '"') ++pos_;
      x.value = src_.substr(b, pos_ - b);
      expect("\"");
      m.push_back(x);
      eat(",");
    }
    return m;
  }
  static bool matches(const Labels& l, const std::vector<Matcher>& ms) {
    for (const Matcher& m : ms) {
      const auto it = l.find(m.label);
      const std::string v = it == l.end() ? "" : it->second;
      const bool re = std::regex_match(v, std::regex(m.value));
      if ((m.op == "=" && v != m.value) || (m.op == "!=" && v == m.value) || (m.op == "=~" && !re) || (m.op == "!~" && re)) {
        return false;
      }
    }
    return true;
  }
  double duration() const {
    const double n = number();
    const char unit = src_[pos_++];
    return unit == 's' ? n : unit == 'm' ? 60 * n : unit == 'h' ? 3600 * n : (fail("expected s, m or h"), 0.0);
  }
  Vector select(const std::string& metric, const std::vector<Matcher>& ms, size_t at) const {
    Vector out;
    for (const auto& [k, y] : scrapes_[at].samples) {
      if (k.name == metric && matches(k.labels, ms)) out[k.labels] = y;
    }
    return out;
  }
  Vector increase(const std::string& metric, const std::vector<Matcher>& ms, double range_s) const {
    const double t_now = scrapes_[at_].t_s;
    size_t first = at_;
    while (first > 0 && t_now - scrapes_[first - 1].t_s <= range_s) --first;
    const Vector now = select(metric, ms, at_);
    const Vector then = select(metric, ms, first);
    Vector out;
    for (const auto& [l, y] : now) {
      const auto it = then.find(l);
      if (it == then.end() || first == at_) continue;  // one sample: no increase (as Prometheus: needs two)
      out[l] = y >= it->second ? y - it->second : y;  // a reset counts from zero
    }
    return out;
  }

  const std::vector<Scrape>& scrapes_;
  mutable std::string src_;
  mutable size_t pos_ = 0;
  mutable size_t at_ = 0;
};

}  // namespace gaze::testing::promql
