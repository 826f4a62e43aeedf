// A robot's session with himmd through libhimm_client: begin an episode, ingest the first
// observations of a recorded episode, recall what earlier episodes saw from the current
// view, prune the frontiers against it, ask for rules, end the episode.
//
//   robot_client RECORDED_EPISODE_DIR [--domain N] [--partition P] [--peer IP]
//                [--interface IP] [--steps N]
//
// Exit codes: 0 done, 1 a call failed, 2 usage.

#include <cstdio>
#include <cstdlib>
#include <string>

#include "himm/client/client.h"
#include "himm/common/episode_format.h"

namespace {

int Fail(const char* what, const himm::Status& st) {
  std::fprintf(stderr, "robot_client: %s: %s\n", what, st.ToString().c_str());
  return 1;
}

// The command line after the recording's folder; false (after saying why) when it is wrong.
bool ParseOptions(int argc, char** argv, himm::client::ClientOptions& options, size_t& steps) {
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--domain") {
      options.dds.domain = std::atoi(argv[i + 1]);
    } else if (flag == "--partition") {
      options.dds.partition = argv[i + 1];
    } else if (flag == "--peer") {
      options.dds.initial_peers.push_back(argv[i + 1]);
    } else if (flag == "--interface") {
      options.dds.interfaces.push_back(argv[i + 1]);
    } else if (flag == "--steps") {
      steps = static_cast<size_t>(std::atoi(argv[i + 1]));
    } else {
      std::fprintf(stderr, "robot_client: unknown option %s\n", flag.c_str());
      return false;
    }
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: robot_client RECORDED_EPISODE_DIR [--domain N] "
                 "[--partition P] [--peer IP] [--interface IP] [--steps N]\n");
    return 2;
  }
  himm::client::ClientOptions options;  // domain: $ROS_DOMAIN_ID, else 0
  size_t steps = 5;
  if (!ParseOptions(argc, argv, options, steps)) return 2;

  auto recording = himm::EpisodeReader::Open(argv[1]);
  if (!recording.ok()) return Fail("open the recorded episode", recording.status());
  auto client = himm::client::Client::Connect(options);
  if (!client.ok()) return Fail("connect", client.status());
  himm::client::Client& himm = **client;
  if (auto st = himm.WaitForServer(20000); !st.ok()) return Fail("find himmd", st);

  himm::Episode episode = (*recording)->episode();
  episode.end_ns = 0;  // open: this robot is still on it
  if (auto r = himm.BeginEpisode(episode); !r.ok()) return Fail("begin the episode", r.status());
  std::printf("begun %s in %s\n", episode.episode_id.c_str(), episode.environment_id.c_str());

  himm::Observation last;
  steps = std::min(steps, (*recording)->step_count());
  for (size_t i = 0; i < steps; ++i) {
    auto obs = (*recording)->LoadStep(i);
    if (!obs.ok()) return Fail("read a step", obs.status());
    auto r = himm.Ingest(*obs);
    if (!r.ok()) return Fail("ingest", r.status());
    std::printf("ingested step %u%s\n", obs->step, r->duplicate ? " (already stored)" : "");
    last = std::move(*obs);
  }

  himm::RecallQuery recall;
  recall.environment_id = episode.environment_id;
  recall.episode_id = episode.episode_id;
  recall.rgb = last.rgb;
  recall.pose = last.pose;
  recall.instruction = episode.instruction.empty() ? "find the refrigerator" : episode.instruction;
  auto recalled = himm.Recall(recall);
  if (!recalled.ok()) return Fail("recall", recalled.status());
  std::printf("recall: %zu candidates, %s\n", recalled->candidates.size(),
              recalled->explore ? "explore" : ("go to " + recalled->selected_episode_id).c_str());

  himm::PruneQuery prune;
  prune.episode_id = episode.episode_id;
  prune.instruction = recall.instruction;
  prune.explore = recalled->explore;
  prune.recalled_episode_id = recalled->selected_episode_id;
  prune.target = recalled->target;
  for (const himm::Evidence& e : recalled->evidence) prune.recalled_poses.push_back(e.region.pose);
  auto pruned = himm.PruneFrontiers(prune);
  if (!pruned.ok()) return Fail("prune frontiers", pruned.status());
  std::printf("frontiers: %zu kept, %zu pruned\n", pruned->kept.size(), pruned->pruned.size());

  himm::RuleQuery rules;
  rules.question = recall.instruction;
  auto found = himm.QueryRules(rules);
  if (!found.ok()) return Fail("query rules", found.status());
  std::printf("rules: %zu\n", found->rules.size());

  auto ended = himm.EndEpisode(episode.episode_id, {});
  if (!ended.ok()) return Fail("end the episode", ended.status());
  std::printf("ended %s\n", episode.episode_id.c_str());
  return 0;
}
