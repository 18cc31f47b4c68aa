// A minimal HTTP GET for tests of the servers' HTTP endpoints (metrics).
#pragma once

#include <string>

namespace predrecon::testing {

// GET `path` from 127.0.0.1:`port` (HTTP/1.1, the server closes); the whole
// answer, head and body; "" when the connection is refused.
std::string HttpGet(int port, const std::string& path);

}  // namespace predrecon::testing
