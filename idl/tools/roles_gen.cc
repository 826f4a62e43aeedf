// himm-roles: writes the table himm-keystore grants DDS topics from (share/himm/security/
// roles.txt): each service of himm/common/services.h and each action part of himm/wire/
// actions.h with the roles its row's Role lets call it. The rows are the one place roles
// are declared; this file is made from them at build time and installed beside the keystore.
//
// Usage: himm-roles OUT.txt        Exit codes: 0 written, 2 usage or I/O error.

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <tuple>

#include "himm/wire/actions.h"
#include "himm/wire/services.h"

namespace {

constexpr const char* kHeader =
    "# Which roles may call each himm service: the DDS permissions that himm-keystore issues\n"
    "# allow an identity to write a service's request topic (rq/himm/<service>Request) and "
    "read\n"
    "# its reply topic (rr/himm/<service>Reply) only for the services of its role. The server\n"
    "# role reads every request topic and writes every reply topic. An action is listed by "
    "its\n"
    "# three services (<action>/_action/send_goal, get_result, cancel_goal); with send_goal "
    "come\n"
    "# its feedback and status topics (rt/himm/<action>/_action/feedback and status), which "
    "the\n"
    "# server writes and the role reads.\n"
    "#\n"
    "# Written by himm-roles from the service rows (himm/common/services.h, himm/wire/\n"
    "# actions.h); edit the rows, not this file.\n"
    "#\n"
    "# service                            roles\n";

void Row(std::string& out, const std::string& service, himm::wire::Role role) {
  std::string line = service;
  line.resize(std::max<size_t>(line.size() + 1, 37), ' ');
  out += line + std::string(himm::GrantedRoles(role)) + "\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: himm-roles OUT.txt\n");
    return 2;
  }
  std::string table = kHeader;
  std::apply(
      [&](auto... svc) {
        (Row(table, std::string(decltype(svc)::kName), decltype(svc)::kRole), ...);
      },
      himm::wire::AllServices{});
  std::apply(
      [&](auto... act) {
        auto add = [&](std::string_view action, himm::wire::Role role) {
          for (const char* part : {"send_goal", "get_result", "cancel_goal"}) {
            Row(table, himm::wire::ActionService(action, part), role);
          }
        };
        (add(decltype(act)::kName, decltype(act)::kRole), ...);
      },
      himm::wire::AllActions{});
  std::ofstream out(argv[1], std::ios::trunc);
  out << table;
  if (!out.flush()) {
    std::fprintf(stderr, "himm-roles: cannot write %s\n", argv[1]);
    return 2;
  }
  return 0;
}
