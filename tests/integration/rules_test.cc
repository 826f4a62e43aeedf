// Semantic memory across processes over DDS: rules extracted from a training episode with
// himmctl, queried, persisted, exported and imported; and extraction through the remote
// reasoner against a local OpenAI-protocol server.

#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "../unit/test_util.h"
#include "harness.h"
#include "himm/common/episode_format.h"
#include "himm/common/image_codec.h"
#include "himm/wire/actions.h"
#include "himm_msgs/msg/EventsPubSubTypes.h"
#include "synthetic_room.h"
#include "topic_reader.h"
// Last: httplib.h's <resolv.h> defines a macro `_res` that breaks Eigen headers.
#include "fake_chat.h"

namespace himm::testing {
namespace rules_test {
namespace {

using nlohmann::json;

const Intrinsics kCamera = PinholeIntrinsics(96, 72, 90);
const std::set<std::string> kWorkflow = {
    "instruction",      "target_object",   "current_state",         "candidate_frontiers",
    "recalled_episode", "rules",           "recall_memory",         "select_frontier",
    "verify_target",    "approach_target", "check_ready_to_answer", "answer"};

class RulesTest : public ::testing::Test {
 protected:
  void StartServer(std::vector<std::string> extra = {}) {
    dds_ = IsolatedDds();
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), dds_, std::move(extra));
    server_->Start();
    client_ = ConnectClient(dds_);
  }

  // A training episode whose robot left the ground-truth corridor (y = 2) three times, saw a
  // rug and a place it classified as a corridor where the corridor went on, and answered
  // wrongly about the sofa without verifying.
  void StoreDeviatingEpisode(const std::string& id) {
    Episode e = SampleEpisode(id, "synthetic-room", "robot-1");
    e.instruction = "What color is the sofa?";
    e.category = "attribute recognition";
    e.split = Split::kTrain;
    e.ground_truth_answer = "blue";
    e.ground_truth_trajectory = {{0.5, 2, 1.2}, {5.5, 2, 1.2}};
    ASSERT_TRUE(client_->BeginEpisode(e).ok());
    const std::vector<Eigen::Vector2d> path = {{0.6, 2.0}, {1.0, 2.0}, {1.2, 3.5}, {1.6, 2.0},
                                               {2.0, 2.0}, {2.2, 3.6}, {2.6, 2.0}, {3.0, 2.0},
                                               {3.2, 3.4}, {3.6, 2.0}, {4.0, 2.0}};
    for (uint32_t s = 0; s < path.size(); ++s) {
      const Pose pose = LevelCamera({path[s].x(), path[s].y(), 1.2}, M_PI);  // facing the sofa
      const RoomView view = RenderRoom(pose, kCamera);
      Observation o;
      o.episode_id = id;
      o.step = s;
      o.stamp_ns = e.start_ns + s;
      o.pose = pose;
      o.intrinsics = kCamera;
      o.rgb = *EncodeRgb(view.bgr, ImageEncoding::kJpeg);
      o.depth = *EncodeDepth(view.depth, ImageEncoding::kPng16Mm);
      o.cognitive_state = CognitiveState::kExploration;
      o.decision_log = "step " + std::to_string(s) + ": exploring toward the west";
      if (path[s].y() == 2.0) {
        Region r;
        r.label = "rug";  // one house's furniture: no landmark that transfers
        r.score = 0.9f;
        r.box = {10, 20, 40, 30};
        o.regions.push_back(r);
        // The place classifier's room, over the whole view: the kind of place the ground
        // truth went on into.
        Region room;
        room.label = "corridor";
        room.score = 0.8f;
        room.box = {0, 0, static_cast<float>(kCamera.width), static_cast<float>(kCamera.height)};
        o.regions.push_back(room);
      }
      auto ack = client_->Ingest(o);
      ASSERT_TRUE(ack.ok()) << ack.status().ToString();
    }
    Outcome wrong;
    wrong.success = Success::kNo;
    wrong.answer = "red";
    wrong.path_length = 9.0;
    ASSERT_TRUE(client_->EndEpisode(id, wrong).ok());
  }

  static json Parse(const ProcessResult& r) { return ParseJsonOutput(r); }

  ProcessResult Ctl(const std::vector<std::string>& args) { return Himmctl(dds_, args); }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
  std::unique_ptr<client::Client> client_;
};

TEST_F(RulesTest, ExtractOverTrainingEpisodesThenQueryPersistedRulesKeyedToTheWorkflow) {
  StartServer();
  StoreDeviatingEpisode("train-dev-1");
  // An open episode and a live one are not training material.
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("live-1", "synthetic-room")).ok());

  auto extracted = Ctl({"--json", "rules", "extract", "--split", "train"});
  ASSERT_EQ(extracted.exit_code, 0) << extracted.err << extracted.out;
  const json x = Parse(extracted);
  EXPECT_EQ(x["extracted"], 1);
  ASSERT_EQ(x["episodes"].size(), 1u);
  const json& ep = x["episodes"][0];
  EXPECT_EQ(ep["outcome"], "in_range") << ep.dump();
  EXPECT_EQ(ep["deviations"], json::array({2, 5, 8})) << "the three excursions";
  EXPECT_GE(ep["added"].get<int>(), 2);

  auto again = Ctl({"--json", "rules", "extract", "--split", "train"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(Parse(again)["skipped"], 1);
  EXPECT_EQ(Parse(again)["added"], 0) << "a second extract adds nothing";

  // The record of an extraction is anyone's to read; an episode without one is NOT_FOUND.
  auto record = client_->GetExtraction("train-dev-1");
  ASSERT_TRUE(record.ok()) << record.status().ToString();
  EXPECT_EQ(record->episode_id, "train-dev-1");
  EXPECT_EQ(record->outcome, "in_range");
  EXPECT_EQ(record->deviations, (std::vector<uint32_t>{2, 5, 8}));
  EXPECT_EQ(record->rules_added, ep["added"].get<uint32_t>());
  EXPECT_FALSE(record->pseudocode.empty());
  auto first = client_->ExtractRules("train-dev-1");
  ASSERT_TRUE(first.ok() && first->already_extracted);
  EXPECT_EQ(*record, first->record);
  EXPECT_EQ(client_->GetExtraction("no-such-episode").status().code(), Code::kNotFound);
  auto none = client_->GetExtraction("live-1");
  EXPECT_EQ(none.status().code(), Code::kNotFound);
  EXPECT_NE(none.status().message().find("were not extracted"), std::string::npos)
      << none.status().ToString();
  EXPECT_EQ(client_->GetExtraction("bad\nid").status().code(), Code::kInvalidArgument);
  auto shown_record = Ctl({"--json", "rules", "extraction", "train-dev-1"});
  ASSERT_EQ(shown_record.exit_code, 0) << shown_record.err;
  EXPECT_EQ(Parse(shown_record)["deviations"], json::array({2, 5, 8}));
  EXPECT_EQ(Parse(shown_record)["pseudocode"], record->pseudocode);
  EXPECT_EQ(Ctl({"rules", "extraction", "live-1"}).exit_code, 4) << "not extracted: not found";

  auto list = Ctl({"--json", "rules", "list"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  const json rules = Parse(list);
  EXPECT_EQ(rules.size(), ep["added"].get<size_t>());
  std::set<std::string> keys;
  for (const auto& r : rules) {
    EXPECT_TRUE(kWorkflow.contains(r["key"].get<std::string>())) << r.dump();
    EXPECT_TRUE(r["form"] == "if_then" || r["form"] == "situation_suggestion" ||
                r["form"] == "problem_solution");
    EXPECT_EQ(r["category"], "attribute recognition");
    EXPECT_EQ(r["sources"][0]["episode_id"], "train-dev-1");
    keys.insert(r["key"]);
  }
  EXPECT_TRUE(keys.contains("select_frontier")) << "the deviations into the corridor";
  for (const auto& r : rules) {
    if (r["key"] != "select_frontier") continue;
    const std::string then = r["then"];
    EXPECT_NE(then.find("into the corridor"), std::string::npos) << then;
    EXPECT_EQ(then.find("rug"), std::string::npos) << "furniture does not transfer: " << then;
  }
  EXPECT_TRUE(keys.contains("verify_target")) << "the wrong answer without verification";

  auto query = Ctl({"--json", "rules", "query", "What colour is the couch?", "-k", "3"});
  ASSERT_EQ(query.exit_code, 0) << query.err;
  const json q = Parse(query);
  ASSERT_FALSE(q["rules"].empty());
  EXPECT_NE(q["prompt"].get<std::string>().find("Rules from past experience"), std::string::npos);
  EXPECT_NE(q["prompt"].get<std::string>().find("[" + q["rules"][0]["key"].get<std::string>()),
            std::string::npos);

  // An operator's query changes nothing stored; a robot's counts its rules as retrieved,
  // persisted across a restart.
  auto retrieved = [&] {
    auto listed = Ctl({"--json", "--timeout", "10000", "rules", "list"});
    EXPECT_EQ(listed.exit_code, 0) << listed.err;
    EXPECT_EQ(Parse(listed).size(), rules.size());
    int n = 0;
    for (const auto& r : Parse(listed)) n += r["retrieved"].get<int>();
    return n;
  };
  EXPECT_EQ(retrieved(), 0) << "himmctl rules query counted a retrieval";
  RuleQuery robot;
  robot.question = "What colour is the couch?";
  robot.k = 3;
  auto used = client_->QueryRules(robot);
  ASSERT_TRUE(used.ok()) << used.status().ToString();
  ASSERT_EQ(server_->Stop(SIGTERM), 0);
  server_->Start();
  EXPECT_EQ(retrieved(), static_cast<int>(used->rules.size()));

  // Export, delete one, import: the missing one comes back, the others merge.
  const std::string file = tmp_.file("rules.json");
  ASSERT_EQ(Ctl({"rules", "export", file}).exit_code, 0);
  const std::string gone = rules[0]["rule_id"];
  ASSERT_EQ(Ctl({"rules", "delete", gone}).exit_code, 0);
  EXPECT_EQ(Ctl({"rules", "delete", gone}).exit_code, 4) << "unknown rule: not found";
  EXPECT_EQ(Ctl({"rules", "show", gone}).exit_code, 4);
  auto imported = Ctl({"--json", "rules", "import", file});
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  EXPECT_EQ(Parse(imported)["added"], 1);
  EXPECT_EQ(Parse(imported)["merged"], rules.size() - 1);
  auto shown = Ctl({"rules", "show", gone, "--json"});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_EQ(Parse(shown)["rule_id"], gone);
  EXPECT_EQ(Parse(shown)["key"], rules[0]["key"]);

  // Bad input: an open episode, an unknown one, a broken import.
  EXPECT_EQ(Ctl({"rules", "extract", "--episodes", "live-1"}).exit_code, 1);
  EXPECT_EQ(client_->ExtractRules("no-such-episode").status().code(), Code::kNotFound);
  EXPECT_EQ(client_->ExtractRules("live-1").status().code(), Code::kFailedPrecondition);
  const std::string broken = tmp_.file("broken.json");
  ASSERT_TRUE(WriteFileBytes(broken, {'{', '}'}).ok());
  EXPECT_EQ(Ctl({"rules", "import", broken}).exit_code, 5);
  Rule bad;
  bad.key = "not a name!";
  bad.when = "x";
  bad.then = "y";
  EXPECT_EQ(client_->ImportRules({bad}).status().code(), Code::kInvalidArgument);
  // The import action checks every rule before it stores a batch: one bad rule past the
  // first batch refuses the set, and nothing of it stays.
  const auto before = client_->ListRules();
  ASSERT_TRUE(before.ok() && !before->empty());
  const size_t stored = before->size();
  std::vector<Rule> set;
  for (int i = 0; i < 100; ++i) {
    Rule r = before->front();
    r.when = "the robot sees landmark " + std::to_string(i);
    r.then = "turn toward landmark " + std::to_string(i);
    set.push_back(r);
  }
  set.push_back(bad);
  auto refused = client_->ImportRuleSet(set);
  EXPECT_EQ(refused.status().code(), Code::kInvalidArgument) << refused.status().ToString();
  EXPECT_NE(refused.status().message().find("rules[100]"), std::string::npos)
      << refused.status().ToString();
  EXPECT_EQ(client_->ListRules()->size(), stored) << "no batch of the refused set stayed";
}

// Every committed change is a change event: himmctl watch, started before the changes, prints
// them as they happen; a plain DDS reader that joins after them all still gets them, in
// order, from the topic's history. Repeats that change nothing are no events.
TEST_F(RulesTest, ChangeEventsReachHimmctlWatchLiveAndAPlainReaderThatJoinsLate) {
  StartServer();
  ChildProcess watch;
  const std::string watch_out = tmp_.file("watch.jsonl");
  std::vector<std::string> args = DdsArgs(dds_, true);
  args.insert(args.end(), {"--json", "watch", "--count", "6", "--for", "60"});
  ASSERT_TRUE(watch.Start(HIMMCTL_BIN, args, watch_out, tmp_.file("watch.err")));

  StoreDeviatingEpisode("train-dev-1");  // begun, ended
  Outcome wrong;
  wrong.success = Success::kNo;
  wrong.answer = "red";
  wrong.path_length = 9.0;
  ASSERT_TRUE(client_->EndEpisode("train-dev-1", wrong).ok());     // the same end: no event
  auto extracted = client_->ExtractRules("train-dev-1", {60000});  // rules added
  ASSERT_TRUE(extracted.ok()) << extracted.status().ToString();
  ASSERT_FALSE(extracted->added.empty());
  ASSERT_TRUE(client_->ExtractRules("train-dev-1", {60000}).ok());  // again: no event
  const Rule first = extracted->added.front();
  ASSERT_TRUE(client_->DeleteRule(first.rule_id).ok());  // rule deleted
  auto imported = client_->ImportRules({first});         // rules added (imported)
  ASSERT_TRUE(imported.ok()) << imported.status().ToString();
  ASSERT_EQ(*imported, 1u);
  ASSERT_TRUE(client_->DeleteEpisode("train-dev-1").ok());  // episode deleted

  struct Expected {
    std::string kind, episode_id, robot_id;
    uint32_t count;
  };
  const uint32_t added = static_cast<uint32_t>(extracted->added.size());
  const std::vector<Expected> expected = {{"episode_begun", "train-dev-1", "robot-1", 0},
                                          {"episode_ended", "train-dev-1", "robot-1", 0},
                                          {"rules_added", "train-dev-1", "robot-1", added},
                                          {"rule_deleted", "", "", 1},
                                          {"rules_added", "", "", 1},
                                          {"episode_deleted", "train-dev-1", "robot-1", 11}};

  TopicReader<himm_msgs::msg::MemoryEvent, himm_msgs::msg::MemoryEventPubSubType> late(
      dds_, "rt/himm/events", wire::TopicReaderQos(wire::kEventHistoryDepth));
  const auto events = late.WaitFor(expected.size(), 20000);
  ASSERT_EQ(events.size(), expected.size());
  for (size_t i = 0; i < events.size(); ++i) {
    const auto& e = events[i];
    EXPECT_EQ(e.seq(), i + 1);
    EXPECT_EQ(e.kind(), expected[i].kind) << i;
    EXPECT_EQ(e.episode_id(), expected[i].episode_id) << i;
    EXPECT_EQ(e.robot_id(), expected[i].robot_id) << i;
    EXPECT_EQ(e.environment_id(), expected[i].robot_id.empty() ? "" : "synthetic-room") << i;
    EXPECT_EQ(e.count(), expected[i].count) << i;
    EXPECT_EQ(e.server_start_ns(), events[0].server_start_ns());
    EXPECT_GT(e.stamp_ns(), e.server_start_ns()) << i;
    if (i > 0) {
      EXPECT_GE(e.stamp_ns(), events[i - 1].stamp_ns()) << i;
    }
  }
  std::vector<std::string> added_ids;
  for (const Rule& r : extracted->added) added_ids.push_back(r.rule_id);
  EXPECT_EQ(events[2].rule_ids(), added_ids);
  EXPECT_EQ(events[3].rule_ids(), std::vector<std::string>{first.rule_id});

  // himmctl watch printed the same six, one JSON object per line, and ended by itself.
  EXPECT_EQ(watch.Wait(), 0) << ReadTextFile(tmp_.file("watch.err"));
  std::istringstream lines(ReadTextFile(watch_out));
  std::vector<json> printed;
  for (std::string line; std::getline(lines, line);) printed.push_back(json::parse(line));
  ASSERT_EQ(printed.size(), expected.size()) << ReadTextFile(watch_out);
  for (size_t i = 0; i < printed.size(); ++i) {
    EXPECT_EQ(printed[i]["sequence"], i + 1);
    EXPECT_EQ(printed[i]["kind"], expected[i].kind);
    EXPECT_EQ(printed[i]["episode_id"], expected[i].episode_id);
    EXPECT_EQ(printed[i]["count"], expected[i].count);
    EXPECT_EQ(printed[i]["stamp_ns"], events[i].stamp_ns());
  }
}

// Rule extraction over a split is the ROS 2 action /himm/distill_rules: himmctl's progress
// bar follows the goal's feedback, Ctrl-C cancels the goal after the episode in hand, and the
// episodes extracted before the cancel stay extracted (a second run skips them). A plain
// reader of the action's status topic sees both goals end, canceled and succeeded.
TEST_F(RulesTest, RulesExtractFollowsTheActionsFeedbackAndCtrlCCancelsKeepingWhatWasDone) {
  FakeChat chat;  // a slow model: each episode's extraction takes two answers of 300 ms
  chat.Answer("write_pseudocode", {R"j({"pseudocode": "while not done: go(pick_frontier())",
                  "variables": ["frontiers"], "functions": ["pick_frontier", "go"]})j",
                                   200, 300});
  chat.Answer("extract_rules", {R"({"rules": [{"key": "pick_frontier", "form": "if_then",
                  "when": "the target is a sofa", "then": "search the living room first",
                  "steps": [2]}]})",
                                200, 300});
  StartServer({"--set", "reasoner.extract_rules=remote", "--set", "reasoner.on_remote_failure=fail",
               "--set", "reasoner.base_url=" + chat.base_url()});
  constexpr uint32_t kEpisodes = 6;
  for (uint32_t i = 1; i <= kEpisodes; ++i) StoreDeviatingEpisode("train-c-" + std::to_string(i));

  ChildProcess ctl;
  std::vector<std::string> args = DdsArgs(dds_, true);
  args.insert(args.end(), {"rules", "extract", "--split", "train"});
  const std::string out = tmp_.file("extract.out"), err = tmp_.file("extract.err");
  ASSERT_TRUE(ctl.Start(HIMMCTL_BIN, args, out, err));
  // Ctrl-C once the first episode's rule is stored.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < until) {
    auto rules = client_->ListRules();
    if (rules.ok() && !rules->empty()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(ctl.Stop(SIGINT), 130) << ReadTextFile(out) << ReadTextFile(err);
  const std::string printed = ReadTextFile(out), logged = ReadTextFile(err);
  EXPECT_NE(logged.find("canceling; the episodes extracted so far stay extracted"),
            std::string::npos)
      << logged;
  EXPECT_NE(logged.find("/" + std::to_string(kEpisodes)), std::string::npos)
      << "the progress bar, from the feedback: " << logged;
  // Each episode takes at least 600 ms: a rate the bar prints is at most about 1.7 a second.
  const std::regex rate(R"(([0-9]+\.[0-9])/s)");
  for (auto m = std::sregex_iterator(logged.begin(), logged.end(), rate);
       m != std::sregex_iterator(); ++m) {
    EXPECT_LE(std::stod((*m)[1].str()), 2.0) << "an episode rate no model reaches: " << logged;
  }
  EXPECT_NE(printed.find("; canceled"), std::string::npos) << printed;

  // What the canceled run finished stays: the second run skips exactly those.
  std::vector<DistillProgress> feedback;
  client::ActionControl<DistillProgress> control;
  control.on_progress = [&](const DistillProgress& p) { feedback.push_back(p); };
  auto again = client_->DistillRules({}, control, {10000});
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_FALSE(again->canceled);
  ASSERT_EQ(again->episodes.size(), kEpisodes);
  const uint32_t before = again->tally.skipped;
  EXPECT_GE(before, 1u) << "at least the episode whose rule was stored";
  EXPECT_LT(before, kEpisodes) << "canceled mid-way, not at the end";
  EXPECT_EQ(again->tally.extracted, kEpisodes - before);
  EXPECT_EQ(again->tally.failed, 0u);
  for (uint32_t i = 0; i < before; ++i) EXPECT_TRUE(again->episodes[i].already_extracted) << i;
  ASSERT_EQ(feedback.size(), kEpisodes) << "one feedback per episode";
  for (uint32_t i = 0; i < kEpisodes; ++i) {
    EXPECT_EQ(feedback[i].done, i + 1);
    EXPECT_EQ(feedback[i].total, kEpisodes);
    EXPECT_EQ(feedback[i].last.episode_id, again->episodes[i].episode_id);
  }
  EXPECT_EQ(feedback.back().tally, again->tally);
  auto records = client_->ListRules();
  ASSERT_TRUE(records.ok());
  EXPECT_EQ(records->size(), 1u) << "the same rule from every episode merges into one";
  EXPECT_EQ(records->front().support, kEpisodes) << "each episode counted once";

  // The status topic: the last array, kept for a late reader, has both goals ended.
  TopicReader<wire::StatusArray, wire::StatusArrayType> status(
      dds_, wire::ActionTopic("distill_rules", "status"), wire::TopicReaderQos(1));
  const auto arrays = status.WaitFor(1, 10000);
  ASSERT_FALSE(arrays.empty());
  std::multiset<int> states;
  for (const auto& g : arrays.back().status_list()) states.insert(g.status());
  EXPECT_EQ(states, (std::multiset<int>{static_cast<int>(wire::GoalState::kSucceeded),
                                        static_cast<int>(wire::GoalState::kCanceled)}));

  // A goal that is not valid is accepted and ends aborted, with the reason.
  auto bad = client_->DistillRules({.episode_ids = {"not an id!"}});
  EXPECT_EQ(bad.status().code(), Code::kInvalidArgument) << bad.status().ToString();
  EXPECT_NE(bad.status().message().find("goal.episode_ids"), std::string::npos);
}

TEST_F(RulesTest, TheRemoteExtractorWritesPAndIsSentItTheLogTheGroundTruthAndTheImages) {
  FakeChat chat;
  chat.Answer("write_pseudocode",
              {R"j({"pseudocode": "while not done: f = pick_frontier(frontiers); go(f)",
                  "variables": ["frontiers", "goal"], "functions": ["pick_frontier", "go"]})j"});
  chat.Answer("extract_rules", {R"({"rules": [{"key": "pick_frontier", "form": "if_then",
                  "when": "the target is a sofa and a frontier leads into the living room",
                  "then": "take that frontier before leaving the room", "steps": [2, 5]}]})"});
  StartServer({"--set", "reasoner.extract_rules=remote", "--set", "reasoner.on_remote_failure=fail",
               "--set", "reasoner.base_url=" + chat.base_url()});
  StoreDeviatingEpisode("train-dev-2");
  auto r = client_->ExtractRules("train-dev-2", {60000});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->added.size(), 1u);
  EXPECT_EQ(r->added[0].key, "pick_frontier") << "keyed to the P the model wrote";
  EXPECT_EQ(r->added[0].sources[0].steps, (std::vector<uint32_t>{2, 5}));
  EXPECT_NE(r->record.pseudocode.find("pick_frontier(frontiers)"), std::string::npos);
  const auto seen = chat.seen();
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].schema_name, "write_pseudocode");
  EXPECT_NE(seen[0].text.find("step 4 [exploration]"), std::string::npos) << "P from the log";
  const auto& sent = seen[1];
  EXPECT_EQ(sent.schema_name, "extract_rules");
  EXPECT_NE(sent.text.find("pick_frontier(frontiers)"), std::string::npos) << "P is in it";
  EXPECT_NE(sent.text.find("step 4 [exploration]"), std::string::npos) << "the reasoning log";
  EXPECT_NE(sent.text.find("Right answer: blue"), std::string::npos);
  EXPECT_NE(sent.text.find("The robot's answer: red"), std::string::npos);
  EXPECT_EQ(sent.images, 3) << "one image per deviation step";
  EXPECT_EQ(sent.decodable_images, 3);

  // A key that is not in P is a malformed answer: asked again, then a clear error.
  chat.Answer("extract_rules", {R"({"rules": [{"key": "teleport", "form": "if_then",
                                    "when": "a", "then": "b", "steps": []}]})"});
  StoreDeviatingEpisode("train-dev-3");
  auto bad = client_->ExtractRules("train-dev-3", {60000});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("teleport"), std::string::npos) << bad.status().ToString();
  // Nothing was recorded: a later run extracts it.
  EXPECT_FALSE(client_->ExtractRules("train-dev-3", {60000}).ok());
}

// Place rules are cross-validated across the houses they were learned in, one house left out
// at a time: a rule taught by two houses of three holds in both when learned from the other,
// one only one house taught holds nowhere else; `rules validate` reports it, --drop deletes it.
TEST_F(RulesTest, ValidateDropsThePlaceRulesThatDidNotHoldInAHouseLeftOut) {
  StartServer();
  for (const auto& [episode, house] : std::vector<std::pair<std::string, std::string>>{
           {"a-1", "house-a"}, {"a-2", "house-a"}, {"b-1", "house-b"}, {"c-1", "house-c"}}) {
    Episode e = SampleEpisode(episode, house, "robot-1");
    e.split = Split::kTrain;
    ASSERT_TRUE(client_->BeginEpisode(e).ok());
  }
  auto rule = [](const std::string& key, const std::string& when, const std::string& then,
                 const std::vector<std::string>& sources) {
    Rule r;
    r.key = key;
    r.form = RuleForm::kSituationSuggestion;
    r.when = when;
    r.then = then;
    r.question = "Find the stove.";
    for (const std::string& s : sources) r.sources.push_back({s, {1}});
    return r;
  };
  const std::string looking = "looking for the stove, with frontiers leading different ways";
  auto imported = client_->ImportRules(
      {rule("select_frontier", looking,
            "prefer the frontier into the kitchen: the stove stood in one", {"a-1", "b-1"}),
       rule("select_frontier", looking,
            "prefer the frontier toward the laundry basket: the stove stood beside one", {"c-1"}),
       rule("verify_target", "answering a question about the stove without having verified it",
            "enter target_verification first", {"a-2"})});
  ASSERT_TRUE(imported.ok()) << imported.status().ToString();
  ASSERT_EQ(*imported, 3u);

  auto dry = Ctl({"--json", "rules", "validate"});
  ASSERT_EQ(dry.exit_code, 0) << dry.err;
  const json verdicts = Parse(dry);
  ASSERT_EQ(verdicts.size(), 2u) << "the place rules: " << dry.out;
  std::string dropped;
  for (const json& v : verdicts) {
    EXPECT_EQ(v["looked"], json({"house-a", "house-b", "house-c"}));
    EXPECT_FALSE(v["deleted"].get<bool>());
    if (v["then"].get<std::string>().find("kitchen") != std::string::npos) {
      EXPECT_TRUE(v["kept"].get<bool>()) << v["reason"];
      EXPECT_EQ(v["tested"], 3);
      EXPECT_EQ(v["confirmed"], 2);
    } else {
      EXPECT_FALSE(v["kept"].get<bool>()) << v["reason"];
      EXPECT_EQ(v["confirmed"], 0);
      dropped = v["rule_id"].get<std::string>();
    }
  }
  ASSERT_FALSE(dropped.empty());
  EXPECT_EQ(client_->ListRules()->size(), 3u) << "nothing deleted without --drop";

  auto drop = Ctl({"rules", "validate", "--drop"});
  ASSERT_EQ(drop.exit_code, 0) << drop.err;
  EXPECT_NE(drop.out.find("2 rules validated: 1 kept, 1 dropped and deleted; 1 other rules kept "
                          "untested"),
            std::string::npos)
      << drop.out;
  auto left = client_->ListRules();
  ASSERT_TRUE(left.ok());
  EXPECT_EQ(left->size(), 2u);
  for (const Rule& r : *left) EXPECT_NE(r.rule_id, dropped);
}

}  // namespace
}  // namespace rules_test
}  // namespace himm::testing
