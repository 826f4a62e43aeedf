// DDS Security end to end: keystores made by deploy/himm-keystore, himmd and himmctl as
// their own processes, each test on its own domain and partition.

#include <gtest/gtest.h>

#include <chrono>
#include <nlohmann/json.hpp>

#include "../unit/test_util.h"
#include "harness.h"

namespace himm::testing {
namespace {

class SecurityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    keystore_ = tmp_.file("keystore");
    Keystore({"create", keystore_});
    for (const auto& [enclave, role] :
         {std::pair{"/himm/server", "server"}, std::pair{"/himm/robots/r1", "robot"},
          std::pair{"/himm/admins/ops", "admin"}}) {
      Keystore({"add", keystore_, enclave, "--role", role, "--partition", dds_.partition});
    }
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), As("/himm/server"));
    server_->Start();
  }

  static void Keystore(const std::vector<std::string>& args) {
    std::vector<std::string> all = {std::string(HIMM_SOURCE_DIR) + "/deploy/himm-keystore"};
    all.insert(all.end(), args.begin(), args.end());
    const ProcessResult r = himm::Run("/bin/bash", all);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }

  // The test's DDS options under `enclave` of `keystore` (default: the fleet's).
  wire::DdsOptions As(const std::string& enclave, std::string keystore = "") const {
    wire::DdsOptions d = dds_;
    d.security.enable = true;
    d.security.keystore = keystore.empty() ? keystore_ : keystore;
    d.security.enclave = enclave;
    return d;
  }

  // himmctl with a short deadline, and how long it took.
  ProcessResult Ctl(const wire::DdsOptions& dds, std::vector<std::string> args,
                    double* seconds = nullptr) {
    args.insert(args.begin(), {"--timeout", "4000"});
    const auto start = std::chrono::steady_clock::now();
    ProcessResult r = Himmctl(dds, args);
    if (seconds != nullptr) {
      *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    return r;
  }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::string keystore_;
  std::unique_ptr<Himmd> server_;
};

TEST_F(SecurityTest, TheFleetsIdentitiesAreServed) {
  for (const char* enclave : {"/himm/robots/r1", "/himm/admins/ops"}) {
    const ProcessResult r = Ctl(As(enclave), {"--json", "status"});
    ASSERT_EQ(r.exit_code, 0) << enclave << ": " << r.err << "\n" << server_->Log();
    EXPECT_EQ(nlohmann::json::parse(r.out)["episodes"], 0);
  }
  EXPECT_NE(server_->Log().find("event=security_on"), std::string::npos);
  EXPECT_NE(server_->Log().find("event=authenticated"), std::string::npos);
}

TEST_F(SecurityTest, ParticipantsWithoutTheFleetsCertificatesGetNoAnswer) {
  // No security at all: the secured himmd does not even show itself.
  double seconds = 0;
  ProcessResult plain = Ctl(dds_, {"status"}, &seconds);
  EXPECT_EQ(plain.exit_code, 3) << plain.out << plain.err;
  EXPECT_LT(seconds, 30);

  // Well-formed certificates under the same enclave names, from another CA.
  const std::string other = tmp_.file("other-keystore");
  Keystore({"create", other});
  Keystore({"add", other, "/himm/admins/ops", "--role", "admin", "--partition", dds_.partition});
  ProcessResult foreign = Ctl(As("/himm/admins/ops", other), {"status"}, &seconds);
  EXPECT_EQ(foreign.exit_code, 3) << foreign.out << foreign.err;
  EXPECT_LT(seconds, 30);
  EXPECT_NE(server_->Log().find("event=authentication_refused"), std::string::npos)
      << server_->Log();

  // And the fleet's own identities still work afterwards.
  EXPECT_EQ(Ctl(As("/himm/robots/r1"), {"status"}).exit_code, 0);
}

TEST_F(SecurityTest, AnExpiredCertificateIsRefused) {
  Keystore({"add", keystore_, "/himm/robots/old", "--role", "robot", "--partition", dds_.partition,
            "--not-before", "20200101000000Z", "--not-after", "20210101000000Z"});
  double seconds = 0;
  ProcessResult r = Ctl(As("/himm/robots/old"), {"status"}, &seconds);
  EXPECT_NE(r.exit_code, 0) << r.out;
  EXPECT_LT(seconds, 30);
  EXPECT_EQ(r.out.find("episodes"), std::string::npos) << "an expired identity was answered";
}

TEST_F(SecurityTest, ARobotMayNotCallTheAdminServices) {
  ProcessResult del = Ctl(As("/himm/robots/r1"), {"--json", "episodes", "delete", "ep-1"});
  EXPECT_EQ(del.exit_code, 6) << del.out << del.err;
  EXPECT_NE(del.out.find("PERMISSION_DENIED"), std::string::npos) << del.out;
  EXPECT_NE(del.out.find("delete_episode"), std::string::npos) << del.out;
  // The same call from an admin reaches himmd (and finds nothing to delete).
  ProcessResult admin = Ctl(As("/himm/admins/ops"), {"episodes", "delete", "ep-1"});
  EXPECT_EQ(admin.exit_code, 4) << admin.out << admin.err;
}

}  // namespace
}  // namespace himm::testing
