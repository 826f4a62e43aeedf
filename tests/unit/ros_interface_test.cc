// The ROS 2 interface package (ros/himm_msgs) must describe the same CDR as the IDL that
// himmd is built from: the same structs, fields in the same order, the same types; for
// actions also the structs rosidl generates around goal, result and feedback. Its .srv
// files are written from the IDL by ros/himm_msgs/srv_from_idl.cmake, which the tests run
// as the package's build does; the comparison below is an implementation of its own.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <tuple>

#include <unistd.h>

#include "himm/wire/actions.h"
#include "himm/wire/services.h"

namespace himm {
namespace ros_interface_test {
namespace {

namespace fs = std::filesystem;

using Fields = std::vector<std::pair<std::string, std::string>>;  // (type, name)

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// IDL type as the ROS 2 interface language writes it.
std::string RosType(std::string idl) {
  static const std::map<std::string, std::string> kPrimitives = {
      {"string", "string"}, {"boolean", "bool"},  {"int8", "int8"},   {"uint8", "uint8"},
      {"int32", "int32"},   {"uint32", "uint32"}, {"int64", "int64"}, {"uint64", "uint64"},
      {"float", "float32"}, {"double", "float64"}};
  std::smatch m;
  if (std::regex_match(idl, m, std::regex(R"(sequence<\s*([\w:]+)\s*,\s*(\d+)\s*>)"))) {
    return RosType(m[1]) + "[<=" + std::string(m[2]) + "]";
  }
  if (std::regex_match(idl, m, std::regex(R"(sequence<\s*([\w:]+)\s*>)"))) {
    return RosType(m[1]) + "[]";
  }
  if (auto it = kPrimitives.find(idl); it != kPrimitives.end()) return it->second;
  const auto colon = idl.rfind("::");
  return colon == std::string::npos ? idl : idl.substr(colon + 2);
}

// struct name -> fields, from every IDL file under `dir`.
std::map<std::string, Fields> ParseIdl(const fs::path& dir) {
  std::map<std::string, Fields> out;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.path().extension() != ".idl") continue;
    const std::string text = std::regex_replace(Slurp(entry.path()), std::regex(R"(//[^\n]*)"), "");
    const std::regex struct_re(R"(struct\s+(\w+)\s*\{([^}]*)\})");
    for (std::sregex_iterator it(text.begin(), text.end(), struct_re), end; it != end; ++it) {
      Fields fields;
      const std::string body = (*it)[2];
      const std::regex field_re(R"(((?:sequence<[^>]+>)|[\w:]+)\s+(\w+)\s*;)");
      for (std::sregex_iterator f(body.begin(), body.end(), field_re); f != end; ++f) {
        fields.emplace_back(RosType((*f)[1]), (*f)[2]);
      }
      out[(*it)[1]] = fields;
    }
  }
  return out;
}

Fields ParseRos(const std::string& text) {
  Fields fields;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    line = line.substr(0, line.find('#'));
    std::istringstream words(line);
    std::string type, name;
    if (words >> type >> name) fields.emplace_back(type, name);
  }
  return fields;
}

// The .srv files the ROS 2 package's build writes, written the same way into a fresh folder.
fs::path WriteServices() {
  const fs::path out = fs::temp_directory_path() / ("himm-srv-" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string command = std::string("\"") + HIMM_CMAKE_COMMAND +
                              "\" -DIDL_DIR=" + HIMM_SOURCE_DIR +
                              "/idl/himm_msgs -DOUT_DIR=" + out.string() + " -P " +
                              HIMM_SOURCE_DIR + "/ros/himm_msgs/srv_from_idl.cmake";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  return out;
}

class RosInterfaceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { srv_ = new fs::path(WriteServices()); }
  static void TearDownTestSuite() {
    fs::remove_all(*srv_);
    delete srv_;
  }
  void SetUp() override {
    root_ = fs::path(HIMM_SOURCE_DIR);
    idl_ = ParseIdl(root_ / "idl/himm_msgs");  // idl/ros2 holds ROS 2's own packages
    ASSERT_FALSE(idl_.empty());
  }
  static fs::path* srv_;
  fs::path root_;
  std::map<std::string, Fields> idl_;
};
fs::path* RosInterfaceTest::srv_ = nullptr;

TEST_F(RosInterfaceTest, EveryMessageMatchesItsIdlStruct) {
  size_t seen = 0;
  for (const auto& entry : fs::directory_iterator(root_ / "ros/himm_msgs/msg")) {
    const std::string name = entry.path().stem();
    ASSERT_TRUE(idl_.contains(name)) << name << ".msg has no IDL struct";
    EXPECT_EQ(ParseRos(Slurp(entry.path())), idl_[name]) << name;
    ++seen;
  }
  EXPECT_GT(seen, 10u);
}

TEST_F(RosInterfaceTest, EveryServiceMatchesItsIdlRequestAndResponse) {
  size_t seen = 0;
  for (const auto& entry : fs::directory_iterator(*srv_)) {
    const std::string name = entry.path().stem();
    const std::string text = Slurp(entry.path());
    const auto split = text.find("\n---\n");
    ASSERT_NE(split, std::string::npos) << name;
    EXPECT_EQ(ParseRos(text.substr(0, split)), idl_[name + "_Request"]) << name << " request";
    EXPECT_EQ(ParseRos(text.substr(split + 5)), idl_[name + "_Response"]) << name << " response";
    ++seen;
  }
  EXPECT_EQ(seen, std::tuple_size_v<wire::AllServices>) << "a .srv file per service";
}

// An .action file holds goal, result and feedback; the IDL has them and the five structs
// rosidl generates around them for the action's services and feedback topic.
TEST_F(RosInterfaceTest, EveryActionMatchesItsIdlGoalResultFeedbackAndWrappers) {
  size_t seen = 0;
  for (const auto& entry : fs::directory_iterator(root_ / "ros/himm_msgs/action")) {
    const std::string name = entry.path().stem();
    const std::string text = Slurp(entry.path());
    const auto first = text.find("\n---\n");
    ASSERT_NE(first, std::string::npos) << name;
    const auto second = text.find("\n---\n", first + 5);
    ASSERT_NE(second, std::string::npos) << name;
    EXPECT_EQ(ParseRos(text.substr(0, first)), idl_[name + "_Goal"]) << name << " goal";
    EXPECT_EQ(ParseRos(text.substr(first + 5, second - first - 5)), idl_[name + "_Result"])
        << name << " result";
    EXPECT_EQ(ParseRos(text.substr(second + 5)), idl_[name + "_Feedback"]) << name << " feedback";
    EXPECT_EQ(idl_[name + "_SendGoal_Request"],
              (Fields{{"UUID", "goal_id"}, {name + "_Goal", "goal"}}))
        << name;
    EXPECT_EQ(idl_[name + "_SendGoal_Response"], (Fields{{"bool", "accepted"}, {"Time", "stamp"}}))
        << name;
    EXPECT_EQ(idl_[name + "_GetResult_Request"], (Fields{{"UUID", "goal_id"}})) << name;
    EXPECT_EQ(idl_[name + "_GetResult_Response"],
              (Fields{{"int8", "status"}, {name + "_Result", "result"}}))
        << name;
    EXPECT_EQ(idl_[name + "_FeedbackMessage"],
              (Fields{{"UUID", "goal_id"}, {name + "_Feedback", "feedback"}}))
        << name;
    ++seen;
  }
  EXPECT_EQ(seen, std::tuple_size_v<wire::AllActions>) << "an .action file per action";
}

TEST_F(RosInterfaceTest, EveryIdlStructHasARosCounterpart) {
  const std::vector<std::string> kActionParts = {"_SendGoal_Request",
                                                 "_SendGoal_Response",
                                                 "_GetResult_Request",
                                                 "_GetResult_Response",
                                                 "_FeedbackMessage",
                                                 "_Goal",
                                                 "_Result",
                                                 "_Feedback"};
  for (const auto& [name, fields] : idl_) {
    const auto part =
        std::find_if(kActionParts.begin(), kActionParts.end(), [&name = name](const auto& p) {
          return name.size() > p.size() && name.compare(name.size() - p.size(), p.size(), p) == 0;
        });
    if (part != kActionParts.end()) {
      const fs::path file =
          root_ / "ros/himm_msgs/action" / (name.substr(0, name.size() - part->size()) + ".action");
      EXPECT_TRUE(fs::exists(file)) << name << " has no " << file;
      continue;
    }
    const auto under = name.rfind('_');
    const bool service_part = under != std::string::npos && (name.substr(under) == "_Request" ||
                                                             name.substr(under) == "_Response");
    const fs::path file = service_part ? *srv_ / (name.substr(0, under) + ".srv")
                                       : root_ / "ros/himm_msgs/msg" / (name + ".msg");
    EXPECT_TRUE(fs::exists(file)) << name << " has no " << file;
  }
}

// A bad field stops the writer with the struct's name instead of writing a wrong .srv.
TEST_F(RosInterfaceTest, TheServiceWriterRefusesWhatItCannotRead) {
  const fs::path idl = fs::temp_directory_path() / ("himm-bad-idl-" + std::to_string(::getpid()));
  fs::create_directories(idl / "srv");
  std::ofstream(idl / "srv/Bad.idl") << "module himm_msgs { module srv {\n"
                                        "struct Bad_Request { string<8> name; };\n"
                                        "struct Bad_Response { boolean ok; };\n"
                                        "}; };\n";
  const std::string command = std::string("\"") + HIMM_CMAKE_COMMAND +
                              "\" -DIDL_DIR=" + idl.string() +
                              " -DOUT_DIR=" + (idl / "out").string() + " -P " + HIMM_SOURCE_DIR +
                              "/ros/himm_msgs/srv_from_idl.cmake 2>" + (idl / "err").string();
  EXPECT_NE(std::system(command.c_str()), 0);
  EXPECT_NE(Slurp(idl / "err").find("Bad_Request"), std::string::npos) << Slurp(idl / "err");
  EXPECT_FALSE(fs::exists(idl / "out/Bad.srv"));
  fs::remove_all(idl);
}

// The roles table himm-keystore grants topics from (written at build time by himm-roles)
// names every service once, with the roles of its row (himm::Role): admins alone for
// kAdmin, robots and admins for the rest.
TEST(SecurityRolesTest, EveryServiceHasTheRolesOfItsRow) {
  std::ifstream in(HIMM_ROLES_FILE);
  ASSERT_TRUE(in) << HIMM_ROLES_FILE << " is missing";
  std::map<std::string, std::string> roles;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream words(line);
    std::string service, role, all;
    words >> service;
    while (words >> role) all += (all.empty() ? "" : " ") + role;
    EXPECT_TRUE(roles.emplace(service, all).second) << service << " is listed twice";
  }
  auto granted = [](wire::Role r) { return r == wire::Role::kAdmin ? "admin" : "robot admin"; };
  std::map<std::string, std::string> rows;
  std::apply(
      [&](auto... svc) {
        ((rows[std::string(decltype(svc)::kName)] = granted(decltype(svc)::kRole)), ...);
      },
      wire::AllServices{});
  // An action's three services; the keystore grants its feedback and status topics with
  // send_goal.
  std::apply(
      [&](auto... act) {
        auto add = [&](std::string_view action, wire::Role role) {
          for (const char* part : {"send_goal", "get_result", "cancel_goal"}) {
            rows[wire::ActionService(action, part)] = granted(role);
          }
        };
        (add(decltype(act)::kName, decltype(act)::kRole), ...);
      },
      wire::AllActions{});
  EXPECT_EQ(roles, rows);
  // What deletes, imports or copies the whole memory is an admin's alone.
  for (const char* admin :
       {"delete_episode", "extract_rules", "delete_rule", "import_rules", "backup_database"}) {
    EXPECT_EQ(rows[admin], "admin") << admin;
  }
}

}  // namespace
}  // namespace ros_interface_test
}  // namespace himm
