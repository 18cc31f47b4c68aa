#include "core/grpc/channel_security.h"

#include <grpcpp/security/credentials.h>

#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace predrecon {
namespace {

absl::StatusOr<std::string> ReadPem(const std::string& path, const char* flag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(flag, " ", path, ": cannot read it"));
  std::ostringstream text;
  text << in.rdbuf();
  if (text.str().find("-----BEGIN ") == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " ", path, ": not a PEM file"));
  }
  return text.str();
}

}  // namespace

absl::Status ChannelSecurity::Validate() const {
  if (tls_cert_file.empty() != tls_key_file.empty()) {
    return absl::InvalidArgumentError("tls_cert, tls_key: a client certificate needs both");
  }
  if (!tls_cert_file.empty() && tls_ca_file.empty()) {
    return absl::InvalidArgumentError("tls_cert: mutual TLS needs --tls_ca (the CA the server's certificate chains to)");
  }
  if (!token_file.empty() && tls_ca_file.empty()) {
    return absl::InvalidArgumentError(
        "token_file: a bearer token is sent only over TLS; give --tls_ca (the CA the server's certificate chains to)");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> ReadClientToken(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("token_file ", path, ": cannot read it"));
  std::ostringstream text;
  text << in.rdbuf();
  for (absl::string_view line : absl::StrSplit(text.str(), '\n')) {
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    for (char c : line) {
      if (c <= ' ' || c > '~') {
        return absl::InvalidArgumentError(
            absl::StrCat("token_file ", path, ": the token's line holds spaces or non-printable characters"));
      }
    }
    return std::string(line);
  }
  return absl::InvalidArgumentError(absl::StrCat("token_file ", path, ": no token in it"));
}

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(const ChannelSecurity& security) {
  if (absl::Status s = security.Validate(); !s.ok()) return s;
  if (!security.tls()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  auto ca = ReadPem(security.tls_ca_file, "tls_ca");
  if (!ca.ok()) return ca.status();
  ssl.pem_root_certs = *ca;
  if (!security.tls_cert_file.empty()) {
    auto cert = ReadPem(security.tls_cert_file, "tls_cert");
    if (!cert.ok()) return cert.status();
    auto key = ReadPem(security.tls_key_file, "tls_key");
    if (!key.ok()) return key.status();
    ssl.pem_cert_chain = *cert;
    ssl.pem_private_key = *key;
  }
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::SslCredentials(ssl);
  if (!security.token_file.empty()) {
    auto token = ReadClientToken(security.token_file);
    if (!token.ok()) return token.status();
    creds = grpc::CompositeChannelCredentials(creds, grpc::AccessTokenCredentials(*token));
  }
  return creds;
}

}  // namespace predrecon
