// A scratch folder of certificates made with openssl for TLS tests: a CA
// (ca.pem/ca.key), a server certificate for localhost and 127.0.0.1
// (server.pem/.key), a client certificate from the CA (client.pem/.key), and
// one from a CA nobody trusts (rogue_client.pem/.key). EC P-256 keys: the
// whole set takes about 0.1 s.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/str_cat.h"

namespace predrecon::testing {

class Pki {
 public:
  Pki() {
    dir_ = std::filesystem::temp_directory_path() / absl::StrCat("predrecon_pki_", getpid(), "_", counter_++);
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    const std::string d = dir_.string();
    // A CA, a server certificate for localhost / 127.0.0.1, a client
    // certificate from the same CA, and one from a CA the server does not trust.
    const std::string script = absl::StrCat(
        "set -e; cd ", d, "; exec >openssl.log 2>&1\n",
        "printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\\n' > san.ext\n",
        "K='-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes'\n",
        "for ca in ca rogue; do openssl req -x509 $K -days 2 -subj /CN=$ca -keyout $ca.key -out $ca.pem; done\n",
        "openssl req $K -subj /CN=localhost -keyout server.key -out server.csr\n",
        "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 -extfile san.ext "
        "-out server.pem\n",
        "openssl req $K -subj /CN=drone-1 -keyout client.key -out client.csr\n",
        "openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 -out client.pem\n",
        "openssl req $K -subj /CN=intruder -keyout rogue_client.key -out rogue_client.csr\n",
        "openssl x509 -req -in rogue_client.csr -CA rogue.pem -CAkey rogue.key -CAcreateserial -days 2 "
        "-out rogue_client.pem\n");
    ok_ = std::system(absl::StrCat("bash -c '", EscapeQuotes(script), "'").c_str()) == 0;
  }
  ~Pki() { std::filesystem::remove_all(dir_); }
  bool ok() const { return ok_; }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name)) << text;
    return Path(name);
  }

 private:
  static std::string EscapeQuotes(const std::string& s) {
    std::string out;
    for (char c : s) {
      if (c == '\'') out += "'\\''";
      else out += c;
    }
    return out;
  }
  static inline int counter_ = 0;
  std::filesystem::path dir_;
  bool ok_ = false;
};

}  // namespace predrecon::testing
