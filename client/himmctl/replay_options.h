#pragma once

// The stored step himmctl recall and himmctl frontiers prune replay recall for. A replay sees
// what was stored before the step's stamp, unless --with-later.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "himm/common/service_types.h"

namespace himm::ctl {

struct ReplayOptions {
  std::string episode;
  uint32_t step = 0;
  uint32_t k = RecallQuery{}.k;
  std::string instruction;
  bool sees_later = false;

  void Register(CLI::App* app) {
    app->add_option("--episode", episode, "The episode whose step is replayed")->required();
    app->add_option("--step", step, "The step whose view is the current one")->required();
    app->add_option("-k", k, "Candidates recalled")
        ->capture_default_str()
        ->check(CLI::Range(1, 100));
    app->add_option("--instruction", instruction,
                    "Instruction to recall for (default: the episode's own)");
    app->add_flag("--with-later", sees_later,
                  "Also use what was stored after the step's stamp (by default a replay sees "
                  "only what the robot could have recalled then)");
  }
  RecallQuery Query() const {
    RecallQuery q;
    q.episode_id = episode;
    q.replay_step = step;
    q.k = k;
    q.instruction = instruction;
    q.replay_sees_later = sees_later;
    return q;
  }
};

}  // namespace himm::ctl
