// The metrics endpoint: a small HTTP/1.1 server on its own port that answers
// GET /metrics with a render function's text (Prometheus text format 0.0.4),
// one connection at a time, each closed after its answer. Other paths get
// 404, other methods 405. Plain POSIX sockets, one thread: a scrape every few
// seconds needs nothing more, and a slow client is cut after 2 s.
//
// Thread-safety: Start and Stop from one thread; render is called from the
// server's thread.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"

namespace predrecon {

class MetricsHttpServer {
 public:
  // Listens on `listen` (HOST:PORT, IPv4 or a host name; port 0 picks a free
  // one). INVALID_ARGUMENT for a malformed address, UNAVAILABLE when it
  // cannot be bound.
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(const std::string& listen,
                                                                  std::function<std::string()> render);
  ~MetricsHttpServer();  // stops
  MetricsHttpServer(const MetricsHttpServer&) = delete;
  MetricsHttpServer& operator=(const MetricsHttpServer&) = delete;

  int port() const { return port_; }
  // Closes the listener and joins the thread. Idempotent.
  void Stop();

 private:
  MetricsHttpServer() = default;
  void Serve();
  void Answer(int fd);

  int listen_fd_ = -1;
  int port_ = 0;
  std::function<std::string()> render_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace predrecon
