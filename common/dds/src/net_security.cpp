#include "gaze/dds/net_security.hpp"

#include "gaze/log_sink.hpp"

#include <openssl/asn1.h>
#include <openssl/bio.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

namespace gaze::dds {

namespace {

std::string without_comments(const std::string& xml) {
  std::string out;
  size_t pos = 0;
  for (;;) {
    const size_t open = xml.find("<!--", pos);
    if (open == std::string::npos) break;
    out.append(xml, pos, open - pos);
    const size_t close = xml.find("-->", open + 4);
    if (close == std::string::npos) return out;
    pos = close + 3;
  }
  out.append(xml, pos, std::string::npos);
  return out;
}

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// The value of attribute `name` in the tag text `tag` ("" if absent).
std::string attribute(const std::string& tag, const std::string& name) {
  size_t pos = 0;
  while ((pos = tag.find(name, pos)) != std::string::npos) {
    const bool word_start = pos > 0 && (tag[pos - 1] == ' ' || tag[pos - 1] == '\t' || tag[pos - 1] == '\n');
    size_t p = pos + name.size();
    while (p < tag.size() && (tag[p] == ' ' || tag[p] == '\t')) ++p;
    if (word_start && p < tag.size() && tag[p] == '=') {
      ++p;
      while (p < tag.size() && (tag[p] == ' ' || tag[p] == '\t')) ++p;
      if (p < tag.size() && (tag[p] == '"' || tag[p] == '\'')) {
        const size_t end = tag.find(tag[p], p + 1);
        if (end != std::string::npos) return tag.substr(p + 1, end - p - 1);
      }
    }
    pos += name.size();
  }
  return "";
}

bool is_loopback(const std::string& itf) {
  return itf.rfind("lo", 0) == 0 || itf.rfind("127.", 0) == 0 || itf == "::1" || itf == "localhost";
}

bool truthy(const char* v) {
  return v && (std::strcmp(v, "1") == 0 || std::strcmp(v, "yes") == 0 || std::strcmp(v, "true") == 0);
}

// The notice of this process (set once at start-up, read by fill_health).
std::atomic<bool> g_plain{false};
std::atomic<int64_t> g_cert_not_after_s{0};  // 0: no expiry warning
std::atomic<int> g_warn_days{30};

// One line a minute while a notice holds (the log of a plain network or a
// certificate near its end). Stopped and joined at exit.
class Reminder {
 public:
  explicit Reminder(LogSink* log) : log_(log), thread_([this] { run(); }) {}
  ~Reminder() {
    {
      std::lock_guard<std::mutex> l(m_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

 private:
  void run() {
    std::unique_lock<std::mutex> l(m_);
    while (!cv_.wait_for(l, std::chrono::seconds(60), [this] { return stop_; })) {
      char notice[96];
      security_notice(notice, sizeof notice, static_cast<int64_t>(std::time(nullptr)));
      if (notice[0] != '\0') logf(log_, LogLevel::kWarn, "security: %s(docs/SECURITY.md)", notice);
    }
  }
  LogSink* log_;
  std::mutex m_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

void start_reminder(LogSink* log) {
  static Reminder reminder(log);  // once per process; joined by the static destructors at exit
}

int64_t days_left(int64_t not_after_s, int64_t now_s) {
  return (not_after_s - now_s) / 86400;
}

}  // namespace

std::string expand_cyclone_vars(const std::string& text) {
  std::string out;
  size_t pos = 0;
  for (;;) {
    const size_t open = text.find("${", pos);
    if (open == std::string::npos) break;
    const size_t close = text.find('}', open + 2);
    if (close == std::string::npos) break;
    out.append(text, pos, open - pos);
    const std::string inner = text.substr(open + 2, close - open - 2);
    const size_t dflt = inner.find(":-");
    const std::string name = inner.substr(0, dflt);
    const char* v = std::getenv(name.c_str());
    if (v && *v) {
      out += v;
    } else if (dflt != std::string::npos) {
      out += inner.substr(dflt + 2);
    }
    pos = close + 1;
  }
  out.append(text, pos, std::string::npos);
  return out;
}

CycloneProfile inspect_cyclone_xml(const std::string& raw) {
  const std::string xml = expand_cyclone_vars(without_comments(raw));
  CycloneProfile p;
  p.has_security = xml.find("<Security>") != std::string::npos || xml.find("<Security ") != std::string::npos;
  size_t pos = 0;
  while ((pos = xml.find("<NetworkInterface", pos)) != std::string::npos) {
    const size_t end = xml.find('>', pos);
    if (end == std::string::npos) break;
    const std::string tag = xml.substr(pos, end - pos);
    pos = end;
    if (tag.rfind("<NetworkInterfaceAddress", 0) == 0) {  // the old form: the text up to the closing tag
      const size_t close = xml.find('<', end + 1);
      if (close != std::string::npos) {
        const std::string item = trim(xml.substr(end + 1, close - end - 1));
        if (!item.empty()) p.interfaces.push_back(item);
      }
      continue;
    }
    if (tag.rfind("<NetworkInterfaces", 0) == 0 || (tag.size() > 17 && tag[17] != ' ' && tag[17] != '/' &&
                                                     tag[17] != '\t' && tag[17] != '\n')) {
      continue;
    }
    std::string itf = attribute(tag, "name");
    if (itf.empty()) itf = attribute(tag, "address");
    if (itf.empty() && attribute(tag, "autodetermine") == "true") itf = "(autodetermine)";
    p.interfaces.push_back(itf.empty() ? "(unnamed)" : itf);
  }
  p.loopback_only = !p.interfaces.empty();
  for (const auto& i : p.interfaces) p.loopback_only = p.loopback_only && is_loopback(i);
  const size_t c = xml.find("<IdentityCertificate>");
  if (c != std::string::npos) {
    const size_t b = c + std::strlen("<IdentityCertificate>");
    const size_t e = xml.find('<', b);
    std::string path = trim(xml.substr(b, e == std::string::npos ? std::string::npos : e - b));
    if (path.rfind("file:", 0) == 0) path = path.substr(5);
    p.identity_certificate = path;
  }
  return p;
}

CycloneProfile inspect_cyclone_uri(const std::string& uri) {
  const std::string u = trim(uri);
  if (!u.empty() && u[0] == '<') return inspect_cyclone_xml(u);
  std::string all;
  std::stringstream items(u);
  for (std::string item; std::getline(items, item, ',');) {
    item = trim(item);
    if (item.empty()) continue;
    if (item[0] == '<') {
      all += item;
      continue;
    }
    std::string path = item.rfind("file://", 0) == 0 ? item.substr(7) : item;
    path = expand_cyclone_vars(path);
    std::ifstream f(path);
    if (!f) throw DdsError("CYCLONEDDS_URI: cannot read the Cyclone configuration '" + path + "'");
    std::stringstream ss;
    ss << f.rdbuf();
    all += ss.str();
  }
  return inspect_cyclone_xml(all);
}

std::optional<CertificateValidity> read_certificate_validity(const std::string& pem_path, std::string& error) {
  BIO* bio = BIO_new_file(pem_path.c_str(), "r");
  if (!bio) {
    error = "cannot read the file";
    return std::nullopt;
  }
  X509* cert = PEM_read_bio_X509(bio, nullptr, nullptr, nullptr);
  BIO_free(bio);
  if (!cert) {
    error = "not a PEM certificate";
    return std::nullopt;
  }
  CertificateValidity v;
  std::tm before{};
  std::tm after{};
  const bool ok = ASN1_TIME_to_tm(X509_get0_notBefore(cert), &before) == 1 &&
                  ASN1_TIME_to_tm(X509_get0_notAfter(cert), &after) == 1;
  X509_free(cert);
  if (!ok) {
    error = "unreadable validity dates";
    return std::nullopt;
  }
  v.not_before_s = static_cast<int64_t>(timegm(&before));
  v.not_after_s = static_cast<int64_t>(timegm(&after));
  return v;
}

std::string format_utc(int64_t epoch_s) {
  const auto t = static_cast<time_t>(epoch_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buf;
}

bool plain_network_allowed_by_env() { return truthy(std::getenv("GAZE_ALLOW_PLAIN_NETWORK")); }

void security_notice(char* out, size_t size, int64_t now_s) {
  if (size == 0) return;
  out[0] = '\0';
  size_t n = 0;
  if (g_plain.load(std::memory_order_relaxed)) {
    const int w = std::snprintf(out, size, "PLAIN NETWORK; ");
    n = w > 0 ? static_cast<size_t>(w) : 0;
  }
  const int64_t after = g_cert_not_after_s.load(std::memory_order_relaxed);
  if (after != 0 && n < size) {
    const int64_t left = days_left(after, now_s);
    if (left < g_warn_days.load(std::memory_order_relaxed)) {
      if (now_s >= after) {
        std::snprintf(out + n, size - n, "CERT EXPIRED; ");
      } else {
        std::snprintf(out + n, size - n, "CERT EXPIRES in %lld days; ", static_cast<long long>(left));
      }
    }
  }
}

void check_network_security(const std::string& uri, bool allow_plain, int warn_days, int64_t now_s, LogSink* log) {
  CycloneProfile p;
  if (!uri.empty()) p = inspect_cyclone_uri(uri);
  if (!p.has_security && !p.loopback_only) {
    std::string itfs;
    for (const auto& i : p.interfaces) itfs += (itfs.empty() ? "" : ", ") + i;
    if (itfs.empty()) itfs = uri.empty() ? "Cyclone's default: the main interface" : "none named: Cyclone picks one";
    const std::string what = "the Cyclone configuration (" + (uri.empty() ? std::string("CYCLONEDDS_URI unset") : uri) +
                             ") has no <Security> section and uses a network interface other than loopback (" + itfs +
                             ")";
    if (!allow_plain) {
      throw DdsError("PLAIN NETWORK refused: " + what +
                     ". Anyone on that network could command the head. Use the secure profile "
                     "(deploy/cyclonedds-robot.xml with GAZE_SECURITY_DIR and GAZE_IDENTITY, docs/SECURITY.md), "
                     "or opt in explicitly with GAZE_ALLOW_PLAIN_NETWORK=1 (or dds.allow_plain_network: true)");
    }
    g_plain = true;
    logf(log, LogLevel::kWarn, "PLAIN NETWORK (allowed by GAZE_ALLOW_PLAIN_NETWORK / dds.allow_plain_network): %s. "
         "Not authenticated, not encrypted; repeated every minute and in the health state", what.c_str());
    start_reminder(log);
  }
  if (!p.has_security || p.identity_certificate.empty()) return;
  std::string error;
  const auto v = read_certificate_validity(p.identity_certificate, error);
  const std::string renew = "renew it on the operator's computer with deploy/security/make-pki.sh PKI renew NAME "
                            "and copy NAME/ to this computer (docs/SECURITY.md, \"Renewing an identity\")";
  if (!v) {
    throw CertificateError("identity certificate " + p.identity_certificate + ": " + error +
                           " (GAZE_SECURITY_DIR and GAZE_IDENTITY choose it; docs/SECURITY.md)");
  }
  const std::string dates = "valid from " + format_utc(v->not_before_s) + " to " + format_utc(v->not_after_s) +
                            ", now " + format_utc(now_s);
  if (now_s < v->not_before_s) {
    throw CertificateError("identity certificate " + p.identity_certificate + " is NOT YET VALID (" + dates +
                           "): is this computer's clock right (chronyc tracking)? Otherwise " + renew);
  }
  if (now_s >= v->not_after_s) {
    throw CertificateError("identity certificate " + p.identity_certificate + " has EXPIRED (" + dates + "): " + renew);
  }
  g_warn_days = warn_days;
  g_cert_not_after_s = v->not_after_s;
  const int64_t left = days_left(v->not_after_s, now_s);
  if (left < warn_days) {
    logf(log, LogLevel::kWarn, "CERT EXPIRES in %lld days: identity certificate %s (%s): %s", static_cast<long long>(left),
         p.identity_certificate.c_str(), dates.c_str(), renew.c_str());
    start_reminder(log);
  }
}

}  // namespace gaze::dds
