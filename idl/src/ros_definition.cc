#include "himm/wire/ros_definition.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>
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

// A definition's fields by type, as far as the wire is concerned: "pkg/Type" -> (type, name)
// per field, constants, comments and default values left out.
using Field = std::pair<std::string, std::string>;
using Definitions = std::map<std::string, std::vector<Field>>;

// "pkg/msg/Type" and "pkg/Type" as "pkg/Type"; a bare type of a section of package `pkg` is
// that package's; a primitive as the wire has it (byte and char are one octet like uint8).
std::string Normalised(std::string_view type, std::string_view pkg) {
  std::string base(type), suffix;
  if (const auto bracket = base.find('['); bracket != std::string::npos) {
    suffix = base.substr(bracket);
    base.resize(bracket);
  }
  static const std::set<std::string_view> primitives = {
      "bool",  "int8",   "uint8",   "int16",   "uint16", "int32",  "uint32",
      "int64", "uint64", "float32", "float64", "string", "wstring"};
  if (base == "byte" || base == "char") {
    base = "uint8";
  } else if (!primitives.contains(base) && !base.starts_with("string<=") &&
             !base.starts_with("wstring<=")) {
    if (const auto msg = base.find("/msg/"); msg != std::string::npos) base.erase(msg, 4);
    if (base.find('/') == std::string::npos) base = std::string(pkg) + "/" + base;
  }
  return base + suffix;
}

std::string_view Trimmed(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

// Parses a ros2msg definition whose first section is `top` ("pkg/Type").
Result<Definitions> Parse(std::string_view text, const std::string& top) {
  Definitions out;
  std::string section = top;
  out[section];
  size_t line_no = 0;
  for (size_t at = 0; at <= text.size();) {
    const size_t end = std::min(text.find('\n', at), text.size());
    std::string_view line = text.substr(at, end - at);
    at = end + 1;
    ++line_no;
    if (const auto hash = line.find('#'); hash != std::string_view::npos)
      line.remove_suffix(line.size() - hash);
    line = Trimmed(line);
    if (line.empty()) continue;
    if (line.find_first_not_of('=') == std::string_view::npos) continue;  // a section's rule
    if (line.starts_with("MSG:")) {
      section = Normalised(Trimmed(line.substr(4)), "");
      if (out.contains(section)) {
        return Status::InvalidArgument("the definition has MSG: " + section + " twice");
      }
      out[section];
      continue;
    }
    const auto space = line.find_first_of(" \t");
    if (space == std::string_view::npos) {
      return Status::InvalidArgument("line " + std::to_string(line_no) + " ('" + std::string(line) +
                                     "') is no field");
    }
    const std::string_view type = line.substr(0, space);
    std::string_view rest = Trimmed(line.substr(space));
    const std::string_view name = rest.substr(0, rest.find_first_of(" \t="));
    if (rest.size() > name.size() && Trimmed(rest.substr(name.size())).starts_with('=')) {
      continue;  // a constant
    }
    const std::string pkg = section.substr(0, section.find('/'));
    out[section].emplace_back(Normalised(type, pkg), std::string(name));
  }
  return out;
}

}  // namespace

Status CompareRosDefinition(std::string_view ros_type, std::string_view definition) {
  HIMM_ASSIGN_OR_RETURN(std::string ours_text, RosMessageDefinition(ros_type));
  const std::string top = Normalised(ros_type, "");
  HIMM_ASSIGN_OR_RETURN(Definitions ours, Parse(ours_text, top));
  auto parsed = Parse(definition, top);
  if (!parsed.ok()) return parsed.status().WithContext("its definition");
  const Definitions& theirs = *parsed;
  // Every type the message uses, from the top, field by field.
  std::vector<std::string> todo = {top};
  std::set<std::string> seen;
  while (!todo.empty()) {
    const std::string type = todo.back();
    todo.pop_back();
    if (!seen.insert(type).second) continue;
    const auto mine = ours.find(type);
    const auto there = theirs.find(type);
    if (there == theirs.end()) {
      return Status::FailedPrecondition("its definition does not define " + type);
    }
    const auto& a = mine->second;
    const auto& b = there->second;
    for (size_t i = 0; i < std::max(a.size(), b.size()); ++i) {
      const std::string want = i < a.size() ? a[i].first + " " + a[i].second : "nothing";
      const std::string got = i < b.size() ? b[i].first + " " + b[i].second : "nothing";
      if (want != got) {
        return Status::FailedPrecondition(type + " field " + std::to_string(i + 1) + " is '" + got +
                                          "' where himm reads '" + want + "'");
      }
      std::string used = a[i].first.substr(0, a[i].first.find('['));
      if (ours.contains(used)) todo.push_back(std::move(used));
    }
  }
  return Status::Ok();
}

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
