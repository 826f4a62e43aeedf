#pragma once

// libhimm_client: the C++ API robots and tools use to talk to himmd over DDS.
//
// Every call has a deadline; calls are retried within it (the protocol makes each call safe
// to repeat: ingest is idempotent on (episode, step), BeginEpisode on the episode id, which
// the client picks when the caller leaves it empty). IngestAsync streams observations with a
// bounded number in flight.

#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "himm/common/clock.h"
#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/wire/dds_options.h"

namespace himm::client {

struct ClientOptions {
  wire::DdsOptions dds;
  // Identifies this client in requests and filters its replies. Default: random per process.
  std::string client_id;
  // Deadline of a call when the caller gives none. Default: 5000 ms.
  int default_timeout_ms = 5000;
  // Sends per call while no reply comes; each waits its share of the deadline. Default: 3.
  int max_attempts = 3;
  // A call answered UNAVAILABLE (server busy or restarting) is re-sent until its deadline,
  // after a pause that starts at retry_backoff_ms and doubles up to max_retry_backoff_ms,
  // each drawn at random between half and all of it (jitter, so that a fleet's retries do
  // not arrive together). Default: on, 50 ms, 2000 ms. No other code is retried.
  bool retry_unavailable = true;
  int retry_backoff_ms = 50;
  int max_retry_backoff_ms = 2000;
  // Largest reply accepted; bigger or malformed replies fail the call with DATA_LOSS.
  // Default: 256 MiB.
  size_t max_reply_bytes = 256u << 20;
  // The clock deadlines, attempts and backoff are measured on (its MonotonicNs); must
  // outlive the client. Default: nullptr, the system clock.
  const Clock* clock = nullptr;
  // Most IngestAsync calls in flight (at most 64, the service history depth); the next one
  // blocks until a reply frees a slot. Default: 16.
  size_t ingest_window = 16;
};

struct CallOptions {
  // Deadline of this call in ms; 0 = ClientOptions::default_timeout_ms.
  int timeout_ms = 0;
};

// What a client has seen on the wire, for operators and tests.
struct ClientStats {
  uint64_t requests_sent = 0;    // every send, retries included
  uint64_t retries = 0;          // sends after the first of a call
  uint64_t replies = 0;          // replies matched to a waiting call
  uint64_t foreign_replies = 0;  // replies for another client (the filter should stop them)
  uint64_t late_replies = 0;     // replies to calls already answered or given up
  // Replies to a call already answered that came from another himmd than the answer: two
  // servers answer on this domain and partition, each with its own memory (see
  // Client::ServersSeen).
  uint64_t replies_from_other_servers = 0;
};

// A himmd as it announces itself in discovery.
struct ServerIdentity {
  std::string host;
  int64_t pid = 0;
  std::string database;

  bool operator==(const ServerIdentity&) const = default;
};

// A subscription to himmd's change events (Client::WatchEvents); destroying it stops the
// callbacks. Destroy it before its Client.
class EventWatch {
 public:
  virtual ~EventWatch() = default;
  // Events received so far, and samples that could not be read (skipped).
  virtual uint64_t received() const = 0;
  virtual uint64_t unreadable() const = 0;
};

// Following and steering one long operation (a ROS 2 action of himmd, docs/protocol.md
// "Actions"), both optional.
template <typename Progress>
struct ActionControl {
  // After each step, on a DDS thread, in order.
  std::function<void(const Progress&)> on_progress;
  // Looked at every 50 ms while the goal runs; once it returns true the goal is canceled
  // (what its finished steps stored stays) and the call returns what was done, `canceled`
  // set.
  std::function<bool()> cancel;
};

// Thread-safe: calls may be made from any number of threads at once.
class Client {
 public:
  // Creates the DDS participant and the endpoints of every service. Does not wait for a
  // server; see WaitForServer.
  static Result<std::unique_ptr<Client>> Connect(const ClientOptions& options);
  ~Client();

  // Waits until a server's endpoints for every service are matched. UNAVAILABLE on timeout.
  Status WaitForServer(int timeout_ms);
  // How many services have matched a server's endpoints so far, of how many.
  std::pair<size_t, size_t> MatchedServices() const;

  Result<BeginResult> BeginEpisode(const Episode& episode, CallOptions call = {});
  // Returns true when the episode had already ended with this outcome.
  Result<bool> EndEpisode(const std::string& episode_id, const Outcome& outcome, int64_t end_ns = 0,
                          CallOptions call = {});
  Result<IngestResult> Ingest(const Observation& obs, CallOptions call = {});
  // Sends without waiting for the reply; blocks while `ingest_window` calls are in flight.
  std::future<Result<IngestResult>> IngestAsync(const Observation& obs, CallOptions call = {});
  Result<Episode> GetEpisode(const std::string& episode_id, CallOptions call = {});
  Result<EpisodePage> ListEpisodes(const EpisodeFilter& filter, CallOptions call = {});
  // `at_or_after` returns the first stored step >= `step`: iterate an episode's steps with it.
  Result<StoredObservation> GetObservation(const std::string& episode_id, uint32_t step,
                                           bool include_images, bool at_or_after = false,
                                           CallOptions call = {});
  Result<uint32_t> DeleteEpisode(const std::string& episode_id, CallOptions call = {});
  Result<ServerInfo> ServerStatus(bool check_integrity = false, CallOptions call = {});
  // Online backup into `path` on himmd's host (absolute, ending in .db, not existing): a
  // consistent copy while robots write. Give it a deadline long enough for the database.
  Result<BackupResult> BackupDatabase(const std::string& path, CallOptions call = {});
  // The episode's map with every observation stored so far.
  Result<MapView> GetMap(const std::string& episode_id, const MapRequest& request = {},
                         CallOptions call = {});

  // The object instances of an environment with their states (filter.label and .state
  // narrow it), and one instance with its sightings and absences (docs/episodic.md).
  Result<ObjectList> ListObjects(const ObjectFilter& filter, CallOptions call = {});
  Result<ObjectHistory> GetObject(int64_t object_id, bool include_png = false,
                                  CallOptions call = {});

  // Splits an instruction into target object, relative objects and relative areas.
  Result<Decomposition> Decompose(const std::string& text, CallOptions call = {});
  // Stored regions matching the instruction's components, target first (see GoalQuery).
  Result<GoalQueryResult> QueryRegions(const GoalQuery& query, CallOptions call = {});

  // Episodic recall for the current view (see RecallQuery).
  Result<RecallResult> Recall(const RecallQuery& query, CallOptions call = {});
  // The current episode's frontiers pruned against a recall result.
  Result<PruneResult> PruneFrontiers(const PruneQuery& query, CallOptions call = {});

  // Semantic memory: extract one episode's rules (idempotent), query, list, delete, import.
  Result<ExtractionResult> ExtractRules(const std::string& episode_id, CallOptions call = {});
  // How one episode's rules were extracted (the record ExtractRules stored); NOT_FOUND when
  // the episode is unknown or its rules were not extracted. Any identity may read it.
  Result<ExtractionRecord> GetExtraction(const std::string& episode_id, CallOptions call = {});
  Result<RuleQueryResult> QueryRules(const RuleQuery& query, CallOptions call = {});
  Result<std::vector<Rule>> ListRules(const std::string& category = "", const std::string& key = "",
                                      CallOptions call = {});
  // NOT_FOUND when no rule has this id.
  Result<Rule> GetRule(const std::string& rule_id, CallOptions call = {});
  Result<bool> DeleteRule(const std::string& rule_id, CallOptions call = {});
  // Returns how many were added; the rest merged into near-duplicates.
  Result<uint32_t> ImportRules(const std::vector<Rule>& rules, CallOptions call = {});

  // The long operations, as himmd's actions. `call.timeout_ms` bounds finding himmd and
  // each of its answers, not the goal, which runs as long as it takes.
  // Rule extraction over many episodes (/himm/distill_rules): each episode's outcome, a
  // failed one included; an error only when the goal itself is refused.
  Result<DistillResult> DistillRules(const DistillGoal& goal,
                                     const ActionControl<DistillProgress>& control = {},
                                     CallOptions call = {});
  // A large rule set stored in batches (/himm/import_rule_set); `done` counts the rules
  // stored or merged.
  Result<ImportProgress> ImportRuleSet(const std::vector<Rule>& rules,
                                       const ActionControl<ImportProgress>& control = {},
                                       CallOptions call = {});

  // Subscribes to himmd's change events (/himm/events: episodes begun, ended and deleted,
  // rules added and deleted). `on_event` runs on a DDS thread, one event at a time in
  // himmd's order; a new subscriber first gets the last 256 himmd still holds. A sample that
  // cannot be read is skipped and counted.
  Result<std::unique_ptr<EventWatch>> WatchEvents(std::function<void(const MemoryEvent&)> on_event);

  const std::string& client_id() const;
  ClientStats stats() const;
  // The himmd this client has discovered on its domain and partition so far, oldest first.
  // More than one means two servers answer it, each with its own memory: a fleet split in
  // two (himmd refuses to start beside another unless dds.allow_other_servers).
  std::vector<ServerIdentity> ServersSeen() const;

  struct Impl;

 private:
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace himm::client
