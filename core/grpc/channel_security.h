// How a client reaches a secured predrecon-server (docs/security.md): TLS
// with the server verified against a CA bundle, optionally a client
// certificate (mutual TLS), optionally the drone's bearer token sent as
// `authorization: Bearer <token>` on every call. predrecon-fly,
// predrecon-replan and predrecon-loadtest take the same four flags
// (--tls_ca, --tls_cert, --tls_key, --token_file; channel_security_flags.h).
//
// A token is sent only over TLS: gRPC refuses call credentials on a
// plaintext channel, and so does Validate().
#pragma once

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace grpc {
class ChannelCredentials;
}  // namespace grpc

namespace predrecon {

struct ChannelSecurity {
  std::string tls_ca_file;    // PEM roots the server's certificate must chain to; empty: plaintext
  std::string tls_cert_file;  // PEM client certificate (mutual TLS), with tls_key_file
  std::string tls_key_file;
  std::string token_file;     // a file whose first non-comment line is this drone's token

  bool tls() const { return !tls_ca_file.empty(); }
  // INVALID_ARGUMENT naming the flag: a cert without a key, a client
  // certificate or a token without --tls_ca.
  absl::Status Validate() const;
};

// Plaintext when `security` has no CA; otherwise TLS (+ client certificate,
// + token). NOT_FOUND / INVALID_ARGUMENT naming the file that does not read.
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(const ChannelSecurity& security);

// The token of a client token file (first line that is not empty or a
// `#` comment, stripped). The message names the file, never the token.
absl::StatusOr<std::string> ReadClientToken(const std::string& path);

}  // namespace predrecon
