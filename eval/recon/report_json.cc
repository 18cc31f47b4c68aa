#include "eval/recon/report_json.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include <google/protobuf/util/json_util.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace predrecon::recon {

absl::StatusOr<google::protobuf::Struct> ReadJsonObject(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::stringstream text;
  text << in.rdbuf();
  google::protobuf::Struct object;
  const auto status = google::protobuf::util::JsonStringToMessage(text.str(), &object);
  if (!status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, " is not a JSON object: ", std::string(status.message())));
  }
  return object;
}

absl::Status WriteJsonObject(const std::string& path, const google::protobuf::Struct& object) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  std::string text;
  if (!google::protobuf::util::MessageToJsonString(object, &text, options).ok()) {
    return absl::InternalError(absl::StrCat("cannot format the JSON for ", path));
  }
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << text;
    if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", tmp));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return absl::UnavailableError(absl::StrCat("cannot replace ", path));
  return absl::OkStatus();
}

absl::Status MergeIntoJsonFile(const std::string& path, const std::string& key, const google::protobuf::Struct& value) {
  auto object = ReadJsonObject(path);
  if (!object.ok()) return object.status();
  *(*object->mutable_fields())[key].mutable_struct_value() = value;
  return WriteJsonObject(path, *object);
}

namespace {

const google::protobuf::Value* ValueAt(const google::protobuf::Struct& object, const std::string& dotted) {
  const google::protobuf::Struct* at = &object;
  const google::protobuf::Value* value = nullptr;
  for (absl::string_view part : absl::StrSplit(dotted, '.')) {
    if (at == nullptr) return nullptr;
    auto it = at->fields().find(std::string(part));
    if (it == at->fields().end()) return nullptr;
    value = &it->second;
    at = value->has_struct_value() ? &value->struct_value() : nullptr;
  }
  return value;
}

}  // namespace

double NumberAt(const google::protobuf::Struct& object, const std::string& dotted, double fallback) {
  const google::protobuf::Value* v = ValueAt(object, dotted);
  if (v == nullptr) return fallback;
  if (v->has_number_value()) return v->number_value();
  if (v->has_bool_value()) return v->bool_value() ? 1.0 : 0.0;
  return fallback;
}

std::string StringAt(const google::protobuf::Struct& object, const std::string& dotted, const std::string& fallback) {
  const google::protobuf::Value* v = ValueAt(object, dotted);
  return v != nullptr && v->has_string_value() ? v->string_value() : fallback;
}

}  // namespace predrecon::recon
