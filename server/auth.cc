#include "server/auth.h"

#include <fstream>
#include <set>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace predrecon {
namespace {

constexpr std::size_t kMinTokenChars = 16;
constexpr std::size_t kMaxTokenChars = 256;

bool TokenCharsOk(absl::string_view token) {
  for (char c : token) {
    if (c <= ' ' || c > '~') return false;
  }
  return true;
}

// Equal in time that depends only on the lengths.
bool ConstantTimeEqual(absl::string_view a, absl::string_view b) {
  const std::size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

}  // namespace

absl::StatusOr<std::vector<TokenEntry>> ParseTokenFile(absl::string_view text) {
  std::vector<TokenEntry> entries;
  std::set<std::string> seen;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    if (const std::size_t hash = line.find('#'); hash != absl::string_view::npos) line = line.substr(0, hash);
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    std::vector<absl::string_view> fields = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (fields.size() != 2) {
      return absl::InvalidArgumentError(
          absl::StrCat("line ", line_number, ": expected a token and its drone ids (comma-separated, or *), got ",
                       fields.size(), " field(s)"));
    }
    TokenEntry entry;
    entry.token = std::string(fields[0]);
    if (entry.token.size() < kMinTokenChars || entry.token.size() > kMaxTokenChars || !TokenCharsOk(entry.token)) {
      return absl::InvalidArgumentError(absl::StrCat("line ", line_number, ": a token must be ", kMinTokenChars, "-",
                                                     kMaxTokenChars, " printable characters without spaces"));
    }
    if (!seen.insert(entry.token).second) {
      return absl::InvalidArgumentError(absl::StrCat("line ", line_number, ": the token of an earlier line again"));
    }
    if (fields[1] == "*") {
      entry.all_drones = true;
    } else {
      for (absl::string_view id : absl::StrSplit(fields[1], ',')) {
        if (id.empty() || id == "*") {
          return absl::InvalidArgumentError(
              absl::StrCat("line ", line_number, ": drone ids are comma-separated names, or a single *"));
        }
        entry.drone_ids.emplace_back(id);
      }
    }
    entries.push_back(std::move(entry));
  }
  if (entries.empty()) return absl::InvalidArgumentError("no tokens (every call would be refused)");
  return entries;
}

namespace {

absl::StatusOr<std::vector<TokenEntry>> ReadTokenFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("token_file ", path, ": cannot read it"));
  std::ostringstream text;
  text << in.rdbuf();
  auto entries = ParseTokenFile(text.str());
  if (!entries.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("token_file ", path, ": ", entries.status().message()));
  }
  return entries;
}

}  // namespace

absl::StatusOr<std::unique_ptr<Authorizer>> Authorizer::Load(const std::string& path) {
  auto entries = ReadTokenFile(path);
  if (!entries.ok()) return entries.status();
  return std::make_unique<Authorizer>(*std::move(entries), path);
}

Authorizer::Authorizer(std::vector<TokenEntry> entries, std::string path)
    : path_(std::move(path)), entries_(std::move(entries)) {}

absl::Status Authorizer::Reload() {
  if (path_.empty()) return absl::FailedPreconditionError("no token file to reload");
  auto entries = ReadTokenFile(path_);
  if (!entries.ok()) return entries.status();
  absl::MutexLock lock(&mu_);
  entries_ = *std::move(entries);
  return absl::OkStatus();
}

int Authorizer::token_count() const {
  absl::ReaderMutexLock lock(&mu_);
  return static_cast<int>(entries_.size());
}

const TokenEntry* Authorizer::Find(absl::string_view authorization, absl::Status* status) const {
  if (authorization.empty()) {
    *status = absl::UnauthenticatedError("no credentials: send metadata \"authorization: Bearer <token>\"");
    return nullptr;
  }
  if (!absl::StartsWith(authorization, kBearerPrefix)) {
    *status = absl::UnauthenticatedError("authorization: expected \"Bearer <token>\"");
    return nullptr;
  }
  const absl::string_view token = authorization.substr(sizeof(kBearerPrefix) - 1);
  const TokenEntry* found = nullptr;
  for (const TokenEntry& entry : entries_) {  // every entry, whether found or not
    if (ConstantTimeEqual(entry.token, token)) found = &entry;
  }
  if (found == nullptr) *status = absl::UnauthenticatedError("authorization: unknown token");
  return found;
}

absl::Status Authorizer::Authorize(absl::string_view authorization, absl::string_view drone_id) const {
  absl::ReaderMutexLock lock(&mu_);
  absl::Status status;
  const TokenEntry* entry = Find(authorization, &status);
  if (entry == nullptr) return status;
  if (entry->all_drones) return absl::OkStatus();
  for (const std::string& id : entry->drone_ids) {
    if (id == drone_id) return absl::OkStatus();
  }
  return absl::PermissionDeniedError(
      absl::StrCat("drone_id: this token is not allowed to act for drone \"", drone_id, "\""));
}

absl::Status Authorizer::Authenticate(absl::string_view authorization) const {
  absl::ReaderMutexLock lock(&mu_);
  absl::Status status;
  return Find(authorization, &status) == nullptr ? status : absl::OkStatus();
}

}  // namespace predrecon
