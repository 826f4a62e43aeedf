// Robot identities from DDS partitions, and who may write which episode.

#include "himm/server/access_policy.h"

#include <gtest/gtest.h>

#include "himm/wire/dds_options.h"
#include "test_util.h"

namespace himm::server {
namespace access_policy_test {
namespace {

using testing::SampleEpisode;

TEST(RobotPartitionsTest, NameEachRobotBelowTheBasePartition) {
  EXPECT_EQ(wire::RobotPartition("", "tb4-02"), "robots/tb4-02");
  EXPECT_EQ(wire::RobotPartition("site-a", "tb4-02"), "site-a/robots/tb4-02");
  EXPECT_EQ(wire::RobotOfEnclave("/himm/robots/tb4-02"), "tb4-02");
  EXPECT_EQ(wire::RobotOfEnclave("/himm/admins/ops"), "");
  EXPECT_EQ(wire::RobotOfEnclave("/himm/robots/"), "");
  EXPECT_EQ(wire::RobotOfEnclave("/himm/robots/a*"), "") << "a wildcard is no robot id";

  EXPECT_EQ(wire::RobotOfPartitions("", {"robots/tb4-02"}), "tb4-02");
  EXPECT_EQ(wire::RobotOfPartitions("site-a", {"site-a/robots/tb4-02"}), "tb4-02");
  EXPECT_EQ(wire::RobotOfPartitions("site-a", {"robots/tb4-02"}), "") << "another base";
  EXPECT_EQ(wire::RobotOfPartitions("", {"robots/*"}), "");
  EXPECT_EQ(wire::RobotOfPartitions("", {"robots/a/b"}), "");
  EXPECT_EQ(wire::RobotOfPartitions("", {"robots/a", "robots/b"}), "") << "two robots";
  EXPECT_EQ(wire::RobotOfPartitions("", {}), "");
}

TEST(RobotPartitionsTest, ClientsAndTheServerMeetInThem) {
  wire::DdsOptions robot;
  robot.partition = "t1";
  robot.security = {};
  EXPECT_EQ(wire::ClientPartitions(robot), std::vector<std::string>{"t1"});
  robot.security.enclave = "/himm/robots/r1";
  EXPECT_EQ(wire::ClientPartitions(robot), std::vector<std::string>{"t1"})
      << "without security the enclave means nothing";
  robot.security.enable = true;
  EXPECT_EQ(wire::ClientPartitions(robot), std::vector<std::string>{"t1/robots/r1"});
  robot.security.enclave = "/himm/admins/ops";
  EXPECT_EQ(wire::ClientPartitions(robot), std::vector<std::string>{"t1"});

  wire::DdsOptions server;
  server.security = {};
  EXPECT_TRUE(wire::ServerPartitions(server).empty());
  server.security.enable = true;
  EXPECT_EQ(wire::ServerPartitions(server), (std::vector<std::string>{"", "robots/*"}));
}

TEST(AuthenticatedCallerTest, IsTheRobotItsPartitionNamesOrAnAdminInTheBase) {
  const Caller robot = AuthenticatedCaller("t1", {"t1/robots/r1"});
  EXPECT_EQ(robot.kind, Caller::Kind::kRobot);
  EXPECT_EQ(robot.robot_id, "r1");
  EXPECT_EQ(robot.ToString(), "robot 'r1'");
  EXPECT_EQ(AuthenticatedCaller("t1", {"t1"}).kind, Caller::Kind::kAdmin);
  EXPECT_EQ(AuthenticatedCaller("", {}).kind, Caller::Kind::kAdmin);
  EXPECT_EQ(AuthenticatedCaller("", {""}).kind, Caller::Kind::kAdmin)
      << "the default partition named explicitly";
  EXPECT_EQ(AuthenticatedCaller("t1", {}).kind, Caller::Kind::kOther);
  EXPECT_EQ(AuthenticatedCaller("t1", {"t1", "t1/robots/r1"}).kind, Caller::Kind::kOther);
  EXPECT_EQ(Caller{}.kind, Caller::Kind::kAnyone);
}

class AccessPolicyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    StoreOptions o;
    o.path = tmp_.file("himm.db");
    auto s = Store::Open(o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    store_ = std::move(s).value();
    ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-b", "env-a", "r2")).ok());
    policy_ = std::make_unique<AccessPolicy>(store_->episodes());
  }

  testing::TempDir tmp_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<AccessPolicy> policy_;
  const Caller r1_ = AuthenticatedCaller("", {"robots/r1"});
  const Caller r2_ = AuthenticatedCaller("", {"robots/r2"});
  const Caller admin_ = AuthenticatedCaller("", {});
  const Caller other_ = AuthenticatedCaller("", {"elsewhere"});
};

TEST_F(AccessPolicyTest, ARobotBeginsOnlyEpisodesInItsOwnName) {
  EXPECT_TRUE(policy_->MayBegin(r1_, SampleEpisode("ep-a", "env-a", "r1")).ok());
  EXPECT_TRUE(policy_->MayBegin(r1_, SampleEpisode("", "env-a", "r1")).ok());
  const Status as_other = policy_->MayBegin(r1_, SampleEpisode("ep-x", "env-a", "r2"));
  EXPECT_EQ(as_other.code(), Code::kPermissionDenied);
  EXPECT_NE(as_other.message().find("robot 'r1'"), std::string::npos) << as_other.message();
  EXPECT_NE(as_other.message().find("'ep-x'"), std::string::npos) << as_other.message();
  // Its own name on another robot's episode id.
  const Status taken = policy_->MayBegin(r1_, SampleEpisode("ep-b", "env-a", "r1"));
  EXPECT_EQ(taken.code(), Code::kPermissionDenied);
  EXPECT_NE(taken.message().find("belongs to robot 'r2'"), std::string::npos) << taken.message();
  EXPECT_TRUE(policy_->MayBegin(admin_, SampleEpisode("ep-y", "env-a", "r2")).ok());
  EXPECT_TRUE(policy_->MayBegin(Caller{}, SampleEpisode("ep-y", "env-a", "r2")).ok());
}

TEST_F(AccessPolicyTest, ARobotWritesOnlyItsOwnEpisodes) {
  EXPECT_TRUE(policy_->MayWrite(r2_, "ingest_observation", "ep-b").ok());
  const Status denied = policy_->MayWrite(r1_, "ingest_observation", "ep-b");
  EXPECT_EQ(denied.code(), Code::kPermissionDenied);
  EXPECT_NE(denied.message().find("ingest_observation"), std::string::npos) << denied.message();
  EXPECT_TRUE(policy_->MayWrite(r1_, "end_episode", "ep-unknown").ok())
      << "the service answers NOT_FOUND";
  EXPECT_TRUE(policy_->MayWrite(admin_, "end_episode", "ep-b").ok());
  EXPECT_EQ(policy_->MayWrite(other_, "end_episode", "ep-b").code(), Code::kPermissionDenied);
}

TEST_F(AccessPolicyTest, OnlyAdminsAdminister) {
  EXPECT_TRUE(policy_->MayAdminister(admin_, "delete_episode").ok());
  EXPECT_TRUE(policy_->MayAdminister(Caller{}, "delete_episode").ok());
  for (const Caller* c : {&r1_, &other_}) {
    const Status s = policy_->MayAdminister(*c, "import_rules");
    EXPECT_EQ(s.code(), Code::kPermissionDenied);
    EXPECT_NE(s.message().find("import_rules"), std::string::npos) << s.message();
  }
}

}  // namespace
}  // namespace access_policy_test
}  // namespace himm::server
