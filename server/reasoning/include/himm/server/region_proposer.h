#pragma once

// Regions for observations that came without any (docs/ros2.md, "Regions for robots without
// a detector"). Most robots publish no detections, and without regions recall by object
// finds nothing. With regions.propose: remote, himmd asks the served vision-language model
// of its chat endpoint (reasoner.base_url, model) for labelled boxes of each such
// observation's image: the template propose_regions, the answer's JSON schema strict, each
// box inside the image and each label valid text, at most max_regions of them; a malformed
// answer is asked again (ChatClient's attempts), then given up and counted.
//
// Ingest never waits on it: an observation goes into a bounded queue (full: skipped and
// counted) that threads of its own (the endpoint's max_concurrency) work off; the regions
// are handed to the sink, which stores them marked as himmd's ("himmd:<model>").

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/common/validation.h"
#include "himm/server/chat_client.h"

namespace himm::server {

struct RegionProposalOptions {
  // "none": observations without regions stay without; "remote": the chat endpoint proposes
  // them. Default: none.
  std::string propose = "none";
  // Observations waiting for a proposal; past it new ones are skipped. Default: 64.
  size_t queue = 64;
  // Regions one answer may hold (1..64). Default: 16.
  uint32_t max_regions = 16;
};

// One observation to propose regions for.
struct ProposalJob {
  int64_t observation_id = 0;
  std::string episode_id;
  uint32_t step = 0;
  Intrinsics intrinsics;
  Image rgb;
};

class RegionProposer {
 public:
  // Hears how each job ended: its regions (their source set; none when the model saw
  // nothing), or why there are none (no valid answer). Its own status is logged and counted.
  using Sink = std::function<Status(const ProposalJob& job, Result<std::vector<Region>> regions)>;

  // INVALID_ARGUMENT for options out of range, a bad URL or a broken template.
  static Result<std::unique_ptr<RegionProposer>> Make(const ChatEndpoint& chat,
                                                      const RegionProposalOptions& options,
                                                      const ValidationLimits& limits);
  ~RegionProposer();

  // Set once, before the first Offer.
  void SetSink(Sink sink) { sink_ = std::move(sink); }
  // Queues `job` without waiting; false when the queue is full (the job is skipped, and the
  // sink does not hear of it).
  bool Offer(ProposalJob job);
  // Waits for the threads to finish their current job; queued ones are dropped.
  void Stop();

  struct Counts {
    uint64_t proposed = 0;  // observations given regions
    uint64_t regions = 0;   // regions stored
    uint64_t empty = 0;     // answered with none
    uint64_t failed = 0;    // no valid answer, or the sink failed
    uint64_t skipped = 0;   // the queue was full
    size_t queued = 0;
    size_t capacity = 0;
  };
  Counts counts() const;
  // "himmd:<model>": the source of the regions it proposes.
  const std::string& source() const { return source_; }

  // The answer's checks, for tests: the regions an answer `a` gives an image of `k`.
  Result<std::vector<Region>> Read(const nlohmann::json& a, const Intrinsics& k) const;

 private:
  RegionProposer(std::unique_ptr<ChatClient> chat, RegionProposalOptions options,
                 ValidationLimits limits);
  void Work();
  void Propose(const ProposalJob& job);

  std::unique_ptr<ChatClient> chat_;
  const RegionProposalOptions options_;
  const ValidationLimits limits_;
  const std::string source_;
  const nlohmann::json schema_;
  Sink sink_;
  mutable Mutex mu_;
  CondVar cv_;
  std::deque<ProposalJob> queue_ HIMM_GUARDED_BY(mu_);
  bool stopping_ HIMM_GUARDED_BY(mu_) = false;
  std::atomic<uint64_t> proposed_{0}, regions_{0}, empty_{0}, failed_{0}, skipped_{0};
  std::vector<std::thread> threads_;
};

}  // namespace himm::server
