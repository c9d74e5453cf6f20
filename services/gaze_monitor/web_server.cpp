#include "web_server.hpp"

#include "gaze/dds/dds.hpp"
#include "gaze/dds/service.hpp"

#include <civetweb.h>

#include <array>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <unistd.h>

namespace gaze::monitor {
namespace {

namespace fs = std::filesystem;

// The page and what it loads: nothing else is served (no directory listing,
// no path from the request reaches the file system).
constexpr std::array<std::pair<const char*, const char*>, 4> kFiles = {{
    {"index.html", "text/html; charset=utf-8"},
    {"app.js", "text/javascript; charset=utf-8"},
    {"uPlot.iife.min.js", "text/javascript; charset=utf-8"},
    {"uPlot.min.css", "text/css; charset=utf-8"},
}};

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("web view: cannot read " + p.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void send(mg_connection* conn, const char* mime, const std::string& body) {
  mg_printf(conn,
            "HTTP/1.1 200 OK\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n"
            "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
            mime, body.size());
  mg_write(conn, body.data(), body.size());
}

// civetweb's own words while it starts (mg_start2 calls this in the starting
// thread): "cannot bind to 127.0.0.1:9470: 98 (Address already in use)".
thread_local std::string start_log;
int log_start_message(const mg_connection*, const char* message) {
  if (start_log.empty() && message) start_log = message;
  return 1;  // logged here (and said in the exception), not on stderr
}

}  // namespace

std::string default_web_dir() {
  std::array<char, 4096> exe{};
  const ssize_t n = readlink("/proc/self/exe", exe.data(), exe.size() - 1);
  if (n <= 0) return "share/gaze/web";
  return (fs::path(std::string(exe.data(), static_cast<size_t>(n))).parent_path().parent_path() / "share/gaze/web").string();
}

WebServer::WebServer(const std::string& address, const std::string& web_dir, const LiveView& view) : view_(view) {
  for (const auto& [name, mime] : kFiles) {
    const fs::path p = fs::path(web_dir) / name;
    if (!fs::is_regular_file(p)) {
      throw std::runtime_error("web view: " + p.string() + " is missing (the build copies the page and uPlot there; "
                               "npm ci --prefix services/gaze_monitor/web, see scripts/install-deps.sh, then cmake again; "
                               "or --web off)");
    }
    files_[std::string("/") + name] = {mime, read_file(p)};
  }
  files_["/"] = files_["/index.html"];

  mg_init_library(0);
  const std::string threads = "2";
  const char* options[] = {"listening_ports", address.c_str(), "num_threads", threads.c_str(),
                           "request_timeout_ms", "5000", nullptr};
  mg_callbacks callbacks{};
  callbacks.log_message = &log_start_message;
  start_log.clear();
  mg_init_data init{};
  init.callbacks = &callbacks;
  init.user_data = this;
  init.configuration_options = options;
  std::array<char, 256> text{};
  unsigned code = 0;
  mg_error_data error{&code, text.data(), text.size()};
  ctx_ = mg_start2(&init, &error);
  if (!ctx_) {
    mg_exit_library();
    std::string why = text[0] ? std::string(text.data()) : std::string("unknown error");
    if (!start_log.empty()) why += " (" + start_log + ")";
    throw std::runtime_error("web view: cannot listen on " + address + ": " + why +
                             " (a port taken by another process? choose another with --web HOST:PORT, 0: a free one)");
  }
  mg_set_request_handler(ctx_, "/", &WebServer::handle, this);
  std::array<mg_server_port, 4> ports{};
  const int np = mg_get_server_ports(ctx_, static_cast<int>(ports.size()), ports.data());
  const std::string host = address.substr(0, address.rfind(':'));
  url_ = "http://" + host + ":" + std::to_string(np > 0 ? ports[0].port : 0) + "/";
}

WebServer::~WebServer() {
  if (ctx_) {
    mg_stop(ctx_);
    mg_exit_library();
  }
}

int WebServer::handle(mg_connection* conn, void* self) { return static_cast<WebServer*>(self)->serve(conn); }

int WebServer::serve(mg_connection* conn) {
  const mg_request_info* ri = mg_get_request_info(conn);
  const std::string uri = ri->local_uri ? ri->local_uri : "/";
  if (std::strcmp(ri->request_method, "GET") != 0) {
    mg_send_http_error(conn, 405, "%s", "only GET");
    return 405;
  }
  if (uri == "/api/info") {
    send(conn, "application/json", view_.info_json());
    return 200;
  }
  if (uri == "/api/state") {
    uint64_t since = 0;
    if (ri->query_string) {
      std::array<char, 32> v{};
      if (mg_get_var(ri->query_string, std::strlen(ri->query_string), "since", v.data(), v.size()) > 0) {
        since = std::strtoull(v.data(), nullptr, 10);
      }
    }
    const int64_t ref = view_.reference_ns();
    send(conn, "application/json",
         view_.state_json(since, ref ? ref : dds::now_ns(), ref ? ref : service::monotonic_ns()));
    return 200;
  }
  if (uri == "/favicon.ico") {  // browsers ask for it: no content, no error in the console
    mg_printf(conn, "HTTP/1.1 204 No Content\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
    return 204;
  }
  const auto it = files_.find(uri);
  if (it == files_.end()) {
    mg_send_http_error(conn, 404, "%s", "not found");
    return 404;
  }
  send(conn, it->second.first.c_str(), it->second.second);
  return 200;
}

}  // namespace gaze::monitor
