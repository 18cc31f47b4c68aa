// The client security flags predrecon-fly, predrecon-replan and
// predrecon-loadtest share: --tls_ca, --tls_cert, --tls_key, --token_file
// (channel_security.h). Link predrecon_channel_security_flags to get them.
#pragma once

#include "core/grpc/channel_security.h"

namespace predrecon {

ChannelSecurity ChannelSecurityFromFlags();

}  // namespace predrecon
