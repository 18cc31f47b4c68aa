// predrecon-server: hosts SurfacePrediction and/or Planner over gRPC.
//
//   predrecon-server --services=spm,planner --listen=0.0.0.0:50051
//
// Prints one line with the bound address when it is ready ("--listen=HOST:0"
// picks a free port), answers grpc.health.v1 per service and server
// reflection, and on SIGINT or SIGTERM reports NOT_SERVING, stops accepting,
// drains calls in flight for up to --grace_period_s and exits 0.
//
// Security (docs/security.md): --tls_cert/--tls_key for TLS, --tls_client_ca
// for mutual TLS, --token_file for per-drone bearer tokens (SIGHUP reloads it).
//
// SurfacePrediction answers UNIMPLEMENTED unless --spm_weights names a
// weights file (Network::Save's format, e.g. models/spm.weights): then the
// inference engine loads it once, warms up and serves with dynamic batching.
// A weights file that does not load is fatal (exit 1, with the reason).
#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "absl/flags/flag.h"
#include "absl/strings/str_join.h"
#include "core/cli.h"
#include "server/server.h"
#include "spm_service/inference_engine.h"

ABSL_FLAG(std::string, listen, "0.0.0.0:50051", "HOST:PORT to listen on; port 0 picks a free port");
ABSL_FLAG(std::string, services, "spm,planner", "comma-separated services to host: spm, planner");
ABSL_FLAG(int, max_receive_mb, 64, "largest request accepted, MiB");
ABSL_FLAG(int, max_send_mb, 64, "largest response sent, MiB");
ABSL_FLAG(double, keepalive_time_s, 30, "seconds between server keepalive pings on idle connections");
ABSL_FLAG(double, keepalive_timeout_s, 10, "seconds to wait for a keepalive ping's answer");
ABSL_FLAG(double, grace_period_s, 10, "on SIGINT/SIGTERM, seconds to let calls in flight finish");
ABSL_FLAG(double, handshake_timeout_s, 10,
          "close a connection that has not finished its HTTP/2 (and TLS) handshake within this many seconds");
ABSL_FLAG(double, max_connection_idle_s, 900,
          "close (GOAWAY) a connection without a call for this many seconds; clients reconnect; 0: never");
ABSL_FLAG(int, max_threads, 0, "largest number of threads serving calls (0: gRPC's default)");
ABSL_FLAG(int, max_points, 1 << 20, "largest point cloud accepted in a request, points");
ABSL_FLAG(int, planner_cache_drones, 8,
          "drones whose map, ESDF and internal space the planner keeps between their requests (least recently used "
          "out first; each costs about its map and ESDF in memory); 0: every request from scratch");
ABSL_FLAG(std::string, metrics_listen, "",
          "HOST:PORT for Prometheus metrics over HTTP (GET /metrics: per-RPC counts by code, latency histograms, "
          "calls in flight); port 0 picks a free port; empty: off");
ABSL_FLAG(int, max_inflight_plan, 2,
          "admission control: Plan calls running at once (0: no admission control for Plan); past it calls queue");
ABSL_FLAG(int, max_inflight_predict, 8,
          "admission control: Predict calls running at once (0: none for Predict); the SPM batches up to "
          "--spm_max_batch of them");
ABSL_FLAG(int, max_queue_per_service, 16,
          "admission control: calls of one service waiting for a slot; a call past it gets RESOURCE_EXHAUSTED");
ABSL_FLAG(int, max_calls_per_drone, 2,
          "admission control: calls of one service one drone_id may have running and queued (and at most one queued)");
ABSL_FLAG(double, max_queue_wait_ms, 1000,
          "admission control: longest wait in the queue before RESOURCE_EXHAUSTED (the call's deadline may end it first)");
ABSL_FLAG(double, retry_pushback_ms, 250,
          "admission control: retry hint of a refused call (grpc-retry-pushback-ms trailer and the message)");
ABSL_FLAG(std::string, tls_cert, "", "PEM certificate chain for TLS (with --tls_key); plaintext if empty");
ABSL_FLAG(std::string, tls_key, "", "PEM private key for TLS (with --tls_cert)");
ABSL_FLAG(std::string, tls_client_ca, "",
          "mutual TLS: PEM CA bundle; every client must present a certificate it signed (needs --tls_cert)");
ABSL_FLAG(std::string, token_file, "",
          "per-drone bearer tokens: lines 'TOKEN DRONE_ID[,DRONE_ID...]' or 'TOKEN *'; Plan and Predict need "
          "'authorization: Bearer TOKEN' allowed for their drone_id (needs --tls_cert); reloaded on SIGHUP");
ABSL_FLAG(bool, open_health, true, "with --token_file: grpc.health.v1 answers callers without a token");
ABSL_FLAG(bool, open_reflection, true, "with --token_file: serve gRPC server reflection (without tokens it always is)");
ABSL_FLAG(std::string, spm_weights, "",
          "SPM weights file to serve SurfacePrediction with; empty: the service answers UNIMPLEMENTED");
ABSL_FLAG(std::string, spm_device, "auto", "SPM device: auto (CUDA when available, else CPU), cpu, cuda, cuda:N");
ABSL_FLAG(int, spm_threads, 2, "SPM LibTorch intra-op threads (fixed)");
ABSL_FLAG(int, spm_max_batch, 8, "largest number of Predict calls the SPM runs as one batch");
ABSL_FLAG(double, spm_batch_window_ms, 2.0, "how long a Predict call waits for others to join its batch, ms");
ABSL_FLAG(bool, spm_fused_batch, false,
          "run a batch as one forward pass (GPU throughput) instead of one pass per call; a drone's prediction then "
          "differs in the last bits with what other drones asked at the same moment");
ABSL_FLAG(int, spm_input_points, 8192, "N_C: points each partial surface is resampled to before the network");
ABSL_FLAG(int, spm_fine_points, 8192, "points of the SPM's fine prediction (a multiple of its coarse count)");

namespace {

pthread_t g_main_thread;

// Async-signal-safe: re-sends a stop (or reload) signal to the main thread.
extern "C" void ForwardStopSignal(int signal_number) { pthread_kill(g_main_thread, signal_number); }

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(
      argc, argv,
      "Hosts the predrecon.v1 SurfacePrediction and Planner services over gRPC.\n"
      "Usage: predrecon-server [--services=spm,planner] [--listen=HOST:PORT] [flags]\n"
      "Health: grpc.health.v1.Health, one status per service; reflection enabled (see --open_reflection).\n"
      "Stops gracefully on SIGINT/SIGTERM (exit 0); SIGHUP reloads --token_file.",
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
  options.handshake_timeout = absl::Seconds(absl::GetFlag(FLAGS_handshake_timeout_s));
  options.max_connection_idle = absl::GetFlag(FLAGS_max_connection_idle_s) == 0
                                    ? absl::InfiniteDuration()
                                    : absl::Seconds(absl::GetFlag(FLAGS_max_connection_idle_s));
  options.max_threads = absl::GetFlag(FLAGS_max_threads);
  const int max_points = absl::GetFlag(FLAGS_max_points);
  if (max_points < 1) {
    std::cerr << "predrecon-server: max_points: must be >= 1\n";
    return 2;
  }
  options.request_limits.max_points = static_cast<std::size_t>(max_points);
  options.metrics_listen = absl::GetFlag(FLAGS_metrics_listen);
  options.planner_cache_drones = absl::GetFlag(FLAGS_planner_cache_drones);
  {
    predrecon::AdmissionLimits admission;
    admission.max_queue = absl::GetFlag(FLAGS_max_queue_per_service);
    admission.max_per_drone = absl::GetFlag(FLAGS_max_calls_per_drone);
    admission.max_queue_wait = absl::Milliseconds(absl::GetFlag(FLAGS_max_queue_wait_ms));
    admission.retry_after = absl::Milliseconds(absl::GetFlag(FLAGS_retry_pushback_ms));
    options.plan_admission = admission;
    options.plan_admission.max_inflight = absl::GetFlag(FLAGS_max_inflight_plan);
    options.predict_admission = admission;
    options.predict_admission.max_inflight = absl::GetFlag(FLAGS_max_inflight_predict);
    // Validate's messages start with the field; name the flag instead.
    const std::pair<const char*, const char*> shared_flags[] = {{"max_queue_wait", "max_queue_wait_ms"},
                                                                {"max_queue", "max_queue_per_service"},
                                                                {"max_per_drone", "max_calls_per_drone"},
                                                                {"retry_after", "retry_pushback_ms"}};
    const std::pair<const char*, const predrecon::AdmissionLimits*> checks[] = {
        {"max_inflight_plan", &options.plan_admission}, {"max_inflight_predict", &options.predict_admission}};
    for (const auto& [inflight_flag, limits] : checks) {
      if (absl::Status s = limits->Validate(); !s.ok()) {
        std::string message(s.message());
        std::string flag = inflight_flag;
        for (const auto& [field, name] : shared_flags) {
          if (message.rfind(std::string(field) + ":", 0) == 0) {
            flag = name;
            break;
          }
        }
        std::cerr << "predrecon-server: " << flag << message.substr(message.find(':')) << "\n";
        return 2;
      }
    }
  }
  options.tls_cert_file = absl::GetFlag(FLAGS_tls_cert);
  options.tls_key_file = absl::GetFlag(FLAGS_tls_key);
  options.tls_client_ca_file = absl::GetFlag(FLAGS_tls_client_ca);
  options.token_file = absl::GetFlag(FLAGS_token_file);
  options.open_health = absl::GetFlag(FLAGS_open_health);
  options.open_reflection = absl::GetFlag(FLAGS_open_reflection);
  const double grace_s = absl::GetFlag(FLAGS_grace_period_s);
  if (!(grace_s >= 0)) {
    std::cerr << "predrecon-server: grace_period_s: must be >= 0\n";
    return 2;
  }

  // The SPM engine (when asked for) before the server, so that it outlives it.
  std::unique_ptr<predrecon::spm::InferenceEngine> engine;
  const std::string spm_weights = absl::GetFlag(FLAGS_spm_weights);
  if (!spm_weights.empty() && !options.enable_spm) {
    std::cerr << "predrecon-server: --spm_weights given but --services has no spm; not loading it\n";
  } else if (!spm_weights.empty()) {
    predrecon::spm::InferenceEngineOptions spm;
    spm.weights_path = spm_weights;
    spm.device = absl::GetFlag(FLAGS_spm_device);
    spm.threads = absl::GetFlag(FLAGS_spm_threads);
    spm.max_batch = absl::GetFlag(FLAGS_spm_max_batch);
    spm.batch_window_ms = absl::GetFlag(FLAGS_spm_batch_window_ms);
    spm.fused_batch = absl::GetFlag(FLAGS_spm_fused_batch);
    spm.input_points = absl::GetFlag(FLAGS_spm_input_points);
    spm.fine_points = absl::GetFlag(FLAGS_spm_fine_points);
    if (absl::Status s = spm.Validate(); !s.ok()) {  // messages start with the field: spm_<field> is the flag
      std::cerr << "predrecon-server: spm_" << s.message() << "\n";
      return 2;
    }
    auto created = predrecon::spm::CreateInferenceEngine(spm);
    if (!created.ok()) {
      std::cerr << "predrecon-server: cannot start the SPM (--spm_weights=" << spm_weights
                << "): " << created.status() << "\n";
      return 1;
    }
    engine = std::move(*created);
    const predrecon::spm::ModelDescription model = *engine->Describe();
    std::cout << "predrecon-server: SPM " << model.model_id
              << (model.model_version.empty() ? "" : " " + model.model_version) << " ("
              << model.parameters << " parameters, N_C " << model.input_points << ", " << model.device << ", "
              << model.threads << " threads, batches of up to " << model.max_batch_size << " within "
              << model.batch_window_ms << " ms)" << std::endl;
    if (model.threads > 1 && std::getenv("OMP_WAIT_POLICY") == nullptr) {
      // Measured on a loaded 2-core machine: 285 ms per SPM call spinning, 15 ms passive.
      std::cout << "predrecon-server: note: OMP_WAIT_POLICY is unset; on a shared or busy machine start with "
                   "OMP_WAIT_POLICY=PASSIVE (or --spm_threads=1): spinning OpenMP barriers slow the SPM badly there"
                << std::endl;
    }
  }

  // Block the stop signals before gRPC starts its threads, so that only
  // sigwait below receives them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGHUP);  // not a stop: reloads the token file
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  // Threads started before main (OpenBLAS's pool, loaded with LibTorch for
  // the SPM) do not block them: one that takes a stop signal hands it to the
  // main thread, where it waits for sigwait, instead of killing the process.
  g_main_thread = pthread_self();
  struct sigaction forward {};
  forward.sa_handler = ForwardStopSignal;
  sigemptyset(&forward.sa_mask);
  forward.sa_flags = SA_RESTART;
  sigaction(SIGINT, &forward, nullptr);
  sigaction(SIGTERM, &forward, nullptr);
  sigaction(SIGHUP, &forward, nullptr);

  predrecon::ServerBackends backends;
  backends.predictor = engine.get();  // null: UNIMPLEMENTED, as before
  auto server = predrecon::PredreconServer::Start(options, backends);
  if (!server.ok()) {
    std::cerr << "predrecon-server: " << server.status().message() << "\n";
    return 1;
  }
  std::cout << "predrecon-server listening on " << (*server)->address()
            << " services=" << absl::StrJoin((*server)->service_names(), ",") << std::endl;
  if ((*server)->metrics_port() != 0) {
    const std::string metrics = absl::GetFlag(FLAGS_metrics_listen);
    std::cout << "predrecon-server metrics on http://" << metrics.substr(0, metrics.rfind(':')) << ":"
              << (*server)->metrics_port() << "/metrics" << std::endl;
  }

  int signal_number = 0;
  for (;;) {
    sigwait(&stop_signals, &signal_number);
    if (signal_number != SIGHUP) break;
    if (options.token_file.empty()) {
      std::cout << "predrecon-server: SIGHUP: no --token_file, nothing to reload" << std::endl;
    } else if (absl::Status s = (*server)->ReloadTokens(); s.ok()) {
      std::cout << "predrecon-server: SIGHUP: reloaded " << options.token_file << std::endl;
    } else {
      std::cout << "predrecon-server: SIGHUP: " << s.message() << "; the tokens in force stay" << std::endl;
    }
  }
  std::cout << "predrecon-server: " << (signal_number == SIGTERM ? "SIGTERM" : "SIGINT")
            << ", draining for up to " << grace_s << " s" << std::endl;
  (*server)->Shutdown(absl::Seconds(grace_s));
  std::cout << "predrecon-server: stopped" << std::endl;
  return 0;
}
