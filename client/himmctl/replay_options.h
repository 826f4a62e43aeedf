#pragma once

// The stored step himmctl recall and himmctl frontiers prune replay recall for.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "himm/common/service_types.h"

namespace himm::ctl {

struct ReplayOptions {
  std::string episode;
  uint32_t step = 0;
  uint32_t k = 10;
  std::string instruction;

  void Register(CLI::App* app) {
    app->add_option("--episode", episode, "The episode whose step is replayed")->required();
    app->add_option("--step", step, "The step whose view is the current one")->required();
    app->add_option("-k", k, "Candidates recalled (default 10)")->check(CLI::Range(1, 100));
    app->add_option("--instruction", instruction,
                    "Instruction to recall for (default: the episode's own)");
  }
  RecallQuery Query() const {
    RecallQuery q;
    q.episode_id = episode;
    q.replay_step = step;
    q.k = k;
    q.instruction = instruction;
    return q;
  }
};

}  // namespace himm::ctl
