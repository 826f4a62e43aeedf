#include "himm/sim/robot_config.h"

#include <gtest/gtest.h>

#include <cmath>

namespace himm {
namespace robot_config_test {
namespace {

sim::RobotConfig Sample() {
  sim::RobotConfig c;
  sim::EpisodePlan p;
  p.house_id = "test-00";
  p.robot_id = "robot-1";
  p.seed = 12796470599185681765ULL;
  p.start_ns = 1798000000000000000;
  c.plans = {p, p};
  c.plans[1].episode = 1;
  c.out = "/tmp/out.jsonl";
  c.png_dir = "/tmp/png";
  c.trace = true;
  c.agent.episodic = false;
  c.agent.max_steps = 77;
  c.agent.recall_k = 3;
  c.agent.min_rule_similarity = 0.1f + 1e-7f;
  c.agent.rule_support = {{"rule-a", 2}, {"rule-b", 0}};
  c.agent.navigation.look_turn = std::nextafter(M_PI / 2, 4.0);  // no short decimal form
  c.agent.exploration.recall_goal_looks = 9;
  c.agent.map.cell_size = 0.05;
  c.agent.call.timeout_ms = 1234;
  c.dds.domain = 17;
  c.dds.partition = "fleet-x";
  c.dds.initial_peers = {"10.77.0.1"};
  c.dds.udp_max_message_bytes = 1400;
  c.dds.security.enable = true;
  c.dds.security.enclave = "/himm/robots/robot-1";
  return c;
}

// What the fleet writes is what the robot runs with, to the last bit of every double.
TEST(RobotConfigTest, TheRobotReadsBackExactlyWhatTheFleetWrote) {
  const sim::RobotConfig c = Sample();
  auto back = sim::RobotConfigFromJson(nlohmann::json::parse(sim::ToJson(c).dump()));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(sim::ToJson(*back), sim::ToJson(c));
  ASSERT_EQ(back->plans.size(), 2u);
  EXPECT_EQ(back->plans[1].episode, 1);
  EXPECT_EQ(back->plans[0].seed, c.plans[0].seed);
  EXPECT_EQ(back->agent.navigation.look_turn, c.agent.navigation.look_turn);
  EXPECT_EQ(back->agent.min_rule_similarity, c.agent.min_rule_similarity);
  EXPECT_EQ(back->agent.rule_support, c.agent.rule_support);
  EXPECT_EQ(back->agent.max_steps, 77u);
  EXPECT_FALSE(back->agent.episodic);
  EXPECT_EQ(back->agent.call.timeout_ms, 1234);
  EXPECT_EQ(back->dds.udp_max_message_bytes, 1400u);
  EXPECT_EQ(back->dds.security.enclave, "/himm/robots/robot-1");
  EXPECT_TRUE(back->trace);
}

TEST(RobotConfigTest, AnAbsentFieldKeepsItsDefault) {
  auto c = sim::RobotConfigFromJson(nlohmann::json{
      {"out", "o.jsonl"}, {"agent", {{"max_steps", 20}}}, {"plans", nlohmann::json::array()}});
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->agent.max_steps, 20u);
  EXPECT_EQ(c->agent.recall_k, agent::AgentOptions{}.recall_k);
  EXPECT_EQ(c->agent.navigation.look_turn, agent::NavigationOptions{}.look_turn);
  EXPECT_EQ(c->dds.transport, "udp");
}

TEST(RobotConfigTest, AWrongFieldIsNamed) {
  auto c = sim::RobotConfigFromJson(
      nlohmann::json{{"out", "o.jsonl"}, {"agent", {{"max_steps", "many"}}}});
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), Code::kInvalidArgument);
  EXPECT_NE(c.status().message().find("max_steps"), std::string::npos) << c.status().message();
  EXPECT_FALSE(sim::RobotConfigFromJson(nlohmann::json{{"plans", nlohmann::json::array()}}).ok());
  EXPECT_FALSE(sim::RobotConfigFromJson(nlohmann::json::array()).ok());
}

}  // namespace
}  // namespace robot_config_test
}  // namespace himm
