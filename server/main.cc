// predrecon-server: hosts SurfacePrediction and/or Planner over gRPC.
//
//   predrecon-server --services=spm,planner --listen=0.0.0.0:50051
//
// Prints one line with the bound address when it is ready ("--listen=HOST:0"
// picks a free port), answers grpc.health.v1 per service and server
// reflection, and on SIGINT or SIGTERM reports NOT_SERVING, stops accepting,
// drains calls in flight for up to --grace_period_s and exits 0.
#include <signal.h>

#include <cstdio>
#include <iostream>

#include "absl/flags/flag.h"
#include "absl/strings/str_join.h"
#include "core/cli.h"
#include "server/server.h"

ABSL_FLAG(std::string, listen, "0.0.0.0:50051", "HOST:PORT to listen on; port 0 picks a free port");
ABSL_FLAG(std::string, services, "spm,planner", "comma-separated services to host: spm, planner");
ABSL_FLAG(int, max_receive_mb, 64, "largest request accepted, MiB");
ABSL_FLAG(int, max_send_mb, 64, "largest response sent, MiB");
ABSL_FLAG(double, keepalive_time_s, 30, "seconds between server keepalive pings on idle connections");
ABSL_FLAG(double, keepalive_timeout_s, 10, "seconds to wait for a keepalive ping's answer");
ABSL_FLAG(double, grace_period_s, 10, "on SIGINT/SIGTERM, seconds to let calls in flight finish");
ABSL_FLAG(int, max_threads, 0, "largest number of threads serving calls (0: gRPC's default)");
ABSL_FLAG(int, max_points, 1 << 20, "largest point cloud accepted in a request, points");
ABSL_FLAG(std::string, tls_cert, "", "PEM certificate chain for TLS (with --tls_key); plaintext if empty");
ABSL_FLAG(std::string, tls_key, "", "PEM private key for TLS (with --tls_cert)");

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(
      argc, argv,
      "Hosts the predrecon.v1 SurfacePrediction and Planner services over gRPC.\n"
      "Usage: predrecon-server [--services=spm,planner] [--listen=HOST:PORT] [flags]\n"
      "Health: grpc.health.v1.Health, one status per service; reflection enabled.\n"
      "Stops gracefully on SIGINT/SIGTERM (exit 0).",
      "server/main.cc");

  predrecon::ServerOptions options;
  options.listen = absl::GetFlag(FLAGS_listen);
  if (absl::Status s = predrecon::ParseServiceList(absl::GetFlag(FLAGS_services), &options); !s.ok()) {
    std::cerr << "predrecon-server: " << s.message() << "\n";
    return 2;
  }
  const int max_receive_mb = absl::GetFlag(FLAGS_max_receive_mb);
  const int max_send_mb = absl::GetFlag(FLAGS_max_send_mb);
  if (max_receive_mb < 1 || max_receive_mb > 2047 || max_send_mb < 1 || max_send_mb > 2047) {
    std::cerr << "predrecon-server: max_receive_mb, max_send_mb: must be in [1, 2047]\n";
    return 2;
  }
  options.max_receive_message_bytes = max_receive_mb << 20;
  options.max_send_message_bytes = max_send_mb << 20;
  options.keepalive_time = absl::Seconds(absl::GetFlag(FLAGS_keepalive_time_s));
  options.keepalive_timeout = absl::Seconds(absl::GetFlag(FLAGS_keepalive_timeout_s));
  options.max_threads = absl::GetFlag(FLAGS_max_threads);
  const int max_points = absl::GetFlag(FLAGS_max_points);
  if (max_points < 1) {
    std::cerr << "predrecon-server: max_points: must be >= 1\n";
    return 2;
  }
  options.request_limits.max_points = static_cast<std::size_t>(max_points);
  options.tls_cert_file = absl::GetFlag(FLAGS_tls_cert);
  options.tls_key_file = absl::GetFlag(FLAGS_tls_key);
  const double grace_s = absl::GetFlag(FLAGS_grace_period_s);
  if (!(grace_s >= 0)) {
    std::cerr << "predrecon-server: grace_period_s: must be >= 0\n";
    return 2;
  }

  // Block the stop signals before gRPC starts its threads, so that only
  // sigwait below receives them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  auto server = predrecon::PredreconServer::Start(options);
  if (!server.ok()) {
    std::cerr << "predrecon-server: " << server.status().message() << "\n";
    return 1;
  }
  std::cout << "predrecon-server listening on " << (*server)->address()
            << " services=" << absl::StrJoin((*server)->service_names(), ",") << std::endl;

  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  std::cout << "predrecon-server: " << (signal_number == SIGTERM ? "SIGTERM" : "SIGINT")
            << ", draining for up to " << grace_s << " s" << std::endl;
  (*server)->Shutdown(absl::Seconds(grace_s));
  std::cout << "predrecon-server: stopped" << std::endl;
  return 0;
}
