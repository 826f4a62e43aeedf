#include "workload.h"

#include "himm/common/child_process.h"
#include "himm/common/episode_format.h"

namespace himm::bench {

Status MakeWorkload(const std::string& make_episode, const std::string& dir, int observations,
                    int width, int height) {
  const ProcessResult gen = Run(
      make_episode, {dir, "--steps", std::to_string(observations), "--width", std::to_string(width),
                     "--height", std::to_string(height), "--rgb-noise", "6", "--open"});
  if (gen.exit_code != 0) return Status::Internal(make_episode + ": " + gen.err);
  return Status::Ok();
}

Result<std::vector<Observation>> LoadWorkload(const std::string& dir) {
  HIMM_ASSIGN_OR_RETURN(auto reader, EpisodeReader::Open(dir));
  std::vector<Observation> obs;
  for (size_t i = 0; i < reader->step_count(); ++i) {
    HIMM_ASSIGN_OR_RETURN(Observation o, reader->LoadStep(i));
    obs.push_back(std::move(o));
  }
  return obs;
}

}  // namespace himm::bench
