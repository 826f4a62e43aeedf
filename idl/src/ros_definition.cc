#include "himm/wire/ros_definition.h"

#include <algorithm>
#include <vector>

#include "himm/wire/cdr_check.h"

namespace himm::wire {

namespace {

// "sensor_msgs::msg::Image" as a field or MSG line names it: "sensor_msgs/Image".
std::string ShortName(std::string_view idl) {
  std::string out(idl);
  if (const auto at = out.find("::msg::"); at != std::string::npos) out.replace(at, 7, "/");
  return out;
}

const char* Primitive(CdrKind kind) {
  switch (kind) {
    case CdrKind::kBool:
      return "bool";
    case CdrKind::kInt8:
      return "int8";
    case CdrKind::kUint8:
      return "uint8";
    case CdrKind::kInt32:
      return "int32";
    case CdrKind::kUint32:
      return "uint32";
    case CdrKind::kInt64:
      return "int64";
    case CdrKind::kUint64:
      return "uint64";
    case CdrKind::kFloat:
      return "float32";
    case CdrKind::kDouble:
      return "float64";
    case CdrKind::kString:
      return "string";
    case CdrKind::kStruct:
      break;
  }
  return "";
}

// The fields of `s`, adding the structs they use to `used` (each once, first use first).
std::string Fields(const CdrStruct& s, std::vector<int32_t>* used) {
  std::string out;
  const auto fields = CdrFields().subspan(s.first_field, s.field_count);
  for (const CdrField& f : fields) {
    if (f.kind == CdrKind::kStruct) {
      out += ShortName(CdrStructs()[static_cast<size_t>(f.type)].name);
      if (std::find(used->begin(), used->end(), f.type) == used->end()) used->push_back(f.type);
    } else {
      out += Primitive(f.kind);
    }
    if (f.array != 0) {
      out += "[" + std::to_string(f.array) + "]";
    } else if (f.sequence) {
      out += f.bound == 0 ? "[]" : "[<=" + std::to_string(f.bound) + "]";
    }
    out += std::string(" ") + f.name + "\n";
  }
  return out;
}

}  // namespace

Result<std::string> RosMessageDefinition(std::string_view ros_type) {
  std::string idl(ros_type);
  for (size_t at; (at = idl.find('/')) != std::string::npos;) idl.replace(at, 1, "::");
  const CdrStruct* type = FindCdrStruct(idl);
  if (type == nullptr) {
    return Status::NotFound("no ROS 2 message " + std::string(ros_type) + " in himm's IDL");
  }
  std::vector<int32_t> used;
  std::string out = Fields(*type, &used);
  // `used` grows while it is walked: the types the used types use come after them.
  for (size_t i = 0; i < used.size(); ++i) {
    const CdrStruct& s = CdrStructs()[static_cast<size_t>(used[i])];
    out += std::string(80, '=') + "\nMSG: " + ShortName(s.name) + "\n" + Fields(s, &used);
  }
  return out;
}

}  // namespace himm::wire
