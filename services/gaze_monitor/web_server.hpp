#pragma once
// gaze_monitor's web view over HTTP (civetweb, the server prometheus-cpp's
// exporter already embeds): the page and its vendored charting library,
// read once at start from the web folder (build/share/gaze/web or the
// installed share/gaze/web), and a JSON API over a LiveView:
//   GET /               the page (index.html)
//   GET /<file>         app.js, uPlot.iife.min.js, uPlot.min.css (only the files listed at start)
//   GET /api/info       mode (live | recording), joints and their limits, ring size
//   GET /api/state?since=SEQ  the cycles after SEQ, every service's health, the QoS events, totals
// Bound to 127.0.0.1 by default (monitor.web_address); two threads, so a
// browser never holds up the monitor's DDS loop (LiveView copies under its
// mutex and serialises outside it).
#include "live_view.hpp"

#include <map>
#include <string>

struct mg_context;
struct mg_connection;

namespace gaze::monitor {

class WebServer {
 public:
  /// address "host:port" (port 0: a free one); web_dir holds index.html and
  /// the files it loads. Throws std::runtime_error with the reason when the
  /// folder is incomplete or the address cannot be bound (port taken).
  WebServer(const std::string& address, const std::string& web_dir, const LiveView& view);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;
  /// "http://HOST:PORT/" with the port actually bound.
  const std::string& url() const { return url_; }

 private:
  static int handle(mg_connection* conn, void* self);
  int serve(mg_connection* conn);
  const LiveView& view_;
  std::map<std::string, std::pair<std::string, std::string>> files_;  ///< path -> (MIME type, body)
  mg_context* ctx_ = nullptr;
  std::string url_;
};

/// The default web folder: share/gaze/web next to the executable's bin/ (the
/// build tree and an installed prefix alike).
std::string default_web_dir();

}  // namespace gaze::monitor
