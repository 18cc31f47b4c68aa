#include "ros_bridge/bag_reader.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <iterator>

#include "absl/strings/str_cat.h"

namespace predrecon::ros_bridge {
namespace {

constexpr uint8_t kOpMessageData = 0x02;
constexpr uint8_t kOpChunk = 0x05;
constexpr uint8_t kOpConnection = 0x07;

// A record's header: its fields by name.
using Fields = std::map<std::string, std::string>;

struct Record {
  Fields header;
  const uint8_t* data = nullptr;
  uint32_t data_len = 0;
};

bool ReadU32(const uint8_t* p, const uint8_t* end, uint32_t* v) {
  if (end - p < 4) return false;
  std::memcpy(v, p, 4);  // little-endian, as the format and x86
  return true;
}

// Fields "len name=value" until `end`; false when malformed.
bool ParseFields(const uint8_t* p, const uint8_t* end, Fields* fields) {
  while (p < end) {
    uint32_t len = 0;
    if (!ReadU32(p, end, &len) || static_cast<std::size_t>(end - p - 4) < len) return false;
    p += 4;
    const std::string field(reinterpret_cast<const char*>(p), len);
    p += len;
    const std::size_t eq = field.find('=');
    if (eq == std::string::npos) return false;
    (*fields)[field.substr(0, eq)] = field.substr(eq + 1);
  }
  return true;
}

// The record at *p (advanced past it); false when cut short or malformed.
bool NextRecord(const uint8_t** p, const uint8_t* end, Record* r) {
  uint32_t header_len = 0;
  if (!ReadU32(*p, end, &header_len) || static_cast<std::size_t>(end - *p - 4) < header_len) return false;
  const uint8_t* h = *p + 4;
  r->header.clear();
  if (!ParseFields(h, h + header_len, &r->header)) return false;
  const uint8_t* d = h + header_len;
  if (!ReadU32(d, end, &r->data_len) || static_cast<std::size_t>(end - d - 4) < r->data_len) return false;
  r->data = d + 4;
  *p = r->data + r->data_len;
  return true;
}

uint32_t FieldU32(const Fields& f, const std::string& name) {
  const auto it = f.find(name);
  uint32_t v = 0;
  if (it != f.end() && it->second.size() >= 4) std::memcpy(&v, it->second.data(), 4);
  return v;
}

}  // namespace

absl::StatusOr<std::vector<BagMessage>> ReadBag(const std::string& path, const std::set<std::string>& topics) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open the bag"));
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  static constexpr char kMagic[] = "#ROSBAG V2.0\n";
  const std::size_t magic_len = sizeof(kMagic) - 1;
  if (bytes.size() < magic_len || std::memcmp(bytes.data(), kMagic, magic_len) != 0) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a ROS bag 2.0 (no \"#ROSBAG V2.0\" line)"));
  }
  struct Connection {
    std::string topic, type;
  };
  std::map<uint32_t, Connection> connections;
  std::vector<BagMessage> messages;
  auto connection = [&](const Record& r) {
    Fields info;
    ParseFields(r.data, r.data + r.data_len, &info);
    Connection c;
    c.topic = r.header.count("topic") ? r.header.at("topic") : info["topic"];
    c.type = info["type"];
    connections[FieldU32(r.header, "conn")] = c;
  };
  auto message = [&](const Record& r) -> absl::Status {
    const auto c = connections.find(FieldU32(r.header, "conn"));
    if (c == connections.end()) return absl::InvalidArgumentError(absl::StrCat(path, ": a message before its connection"));
    if (!topics.empty() && !topics.count(c->second.topic)) return absl::OkStatus();
    const auto t = r.header.find("time");
    if (t == r.header.end() || t->second.size() != 8) return absl::InvalidArgumentError(absl::StrCat(path, ": a message without time"));
    uint32_t sec = 0, nsec = 0;
    std::memcpy(&sec, t->second.data(), 4);
    std::memcpy(&nsec, t->second.data() + 4, 4);
    messages.push_back({ros::Time(sec, nsec), c->second.topic, c->second.type,
                        std::vector<uint8_t>(r.data, r.data + r.data_len)});
    return absl::OkStatus();
  };

  const uint8_t* p = bytes.data() + magic_len;
  const uint8_t* end = bytes.data() + bytes.size();
  Record r;
  while (p < end) {
    if (!NextRecord(&p, end, &r)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": cut short or malformed at byte ", p - bytes.data()));
    }
    const auto op = r.header.find("op");
    if (op == r.header.end() || op->second.size() != 1) continue;
    const uint8_t code = static_cast<uint8_t>(op->second[0]);
    if (code == kOpConnection) {
      connection(r);
    } else if (code == kOpChunk) {
      const std::string compression = r.header.count("compression") ? r.header.at("compression") : "none";
      if (compression != "none") {
        return absl::UnimplementedError(absl::StrCat(path, ": ", compression,
                                                     " chunks are not read (record without compression, or "
                                                     "`rosbag decompress` it)"));
      }
      const uint8_t* q = r.data;
      const uint8_t* chunk_end = r.data + r.data_len;
      Record inner;
      while (q < chunk_end) {
        if (!NextRecord(&q, chunk_end, &inner)) {
          return absl::InvalidArgumentError(absl::StrCat(path, ": a chunk is malformed"));
        }
        const auto inner_op = inner.header.find("op");
        if (inner_op == inner.header.end() || inner_op->second.size() != 1) continue;
        if (static_cast<uint8_t>(inner_op->second[0]) == kOpConnection) {
          connection(inner);
        } else if (static_cast<uint8_t>(inner_op->second[0]) == kOpMessageData) {
          if (absl::Status s = message(inner); !s.ok()) return s;
        }
      }
    } else if (code == kOpMessageData) {
      if (absl::Status s = message(r); !s.ok()) return s;
    }
  }
  std::stable_sort(messages.begin(), messages.end(),
                   [](const BagMessage& a, const BagMessage& b) { return a.time < b.time; });
  return messages;
}

}  // namespace predrecon::ros_bridge
