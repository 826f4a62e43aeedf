#include "himm/agent/agent.h"

#include "task_run.h"

namespace himm::agent {

Agent::Agent(client::Client& client, Robot& robot, AgentOptions options)
    : client_(client), robot_(robot), o_(std::move(options)) {}

Result<TaskResult> Agent::Run(const Task& task) {
  TaskRun run(client_, robot_, o_, task);
  return run.Run();
}

}  // namespace himm::agent
