// Per-drone bearer tokens for predrecon-server (issue 15, item 4).
//
// A token file names who may plan and predict for which drone:
//
//   # token                            drone ids (comma-separated; * for every drone)
//   4b1f0c8e2d6a9f3b7c5e1a0d8f6b2c4e   drone-1
//   9e8d7c6b5a4f3e2d1c0b9a8f7e6d5c4b   drone-2,drone-3
//   0f1e2d3c4b5a69788796a5b4c3d2e1f0   *
//
// One entry per line, `#` starts a comment; a token is 16-256 printable
// ASCII characters without spaces, and appears once. A call presents its
// token as gRPC metadata `authorization: Bearer <token>`. Authorize() answers
// UNAUTHENTICATED when the call has no token or an unknown one, and
// PERMISSION_DENIED when the token is not for the request's drone_id: a
// drone's map cache and internal space (keyed by drone_id) are reachable
// only with its own token. No message names a token, and nothing here logs.
//
// Tokens are compared in time independent of where they differ, against
// every entry (no early exit): a caller cannot learn a token byte by byte.
//
// The file is read by Load and again by Reload (predrecon-server on SIGHUP):
// a file that does not parse leaves the tokens in force unchanged.
//
// Thread-safety: Authorize, Authenticate and Reload may be called from any thread.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"

namespace predrecon {

// The metadata key and scheme of a call's token.
inline constexpr char kAuthorizationKey[] = "authorization";
inline constexpr char kBearerPrefix[] = "Bearer ";

struct TokenEntry {
  std::string token;
  std::vector<std::string> drone_ids;  // empty when all_drones
  bool all_drones = false;
};

// Parses a token file's text. INVALID_ARGUMENT names the line (never the token).
absl::StatusOr<std::vector<TokenEntry>> ParseTokenFile(absl::string_view text);

class Authorizer {
 public:
  // Reads and parses `path`; INVALID_ARGUMENT / NOT_FOUND naming the file.
  static absl::StatusOr<std::unique_ptr<Authorizer>> Load(const std::string& path);
  // From entries in memory (tests).
  explicit Authorizer(std::vector<TokenEntry> entries, std::string path = "");

  // Reads the file again; on error the tokens in force stay as they were.
  absl::Status Reload();

  // `authorization` is the call's metadata value (empty when absent).
  // OK when it carries a known token allowed for `drone_id`.
  absl::Status Authorize(absl::string_view authorization, absl::string_view drone_id) const;
  // OK when it carries any known token (calls that name no drone).
  absl::Status Authenticate(absl::string_view authorization) const;

  int token_count() const;
  const std::string& path() const { return path_; }

 private:
  // The entry the metadata's token matches, or null (with the status to answer).
  const TokenEntry* Find(absl::string_view authorization, absl::Status* status) const
      ABSL_SHARED_LOCKS_REQUIRED(mu_);

  const std::string path_;
  mutable absl::Mutex mu_;
  std::vector<TokenEntry> entries_ ABSL_GUARDED_BY(mu_);
};

}  // namespace predrecon
