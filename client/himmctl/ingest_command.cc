// himmctl ingest DIR: streams a recorded episode (docs/episode-format.md) into himmd.
// The whole recording is read and checked first, so a malformed one stores nothing; a
// failure while streaming says how many steps were stored and how to resume. Idempotent:
// ingesting the same directory again stores nothing new.

#include <deque>
#include <future>
#include <map>
#include <set>
#include <sstream>

#include "command.h"
#include "himm/common/clock.h"
#include "himm/common/episode_format.h"
#include "himm/common/validation.h"
#include "progress.h"

namespace himm::ctl {
namespace {

// Reads every step of the recording with its files and checks it as himmd will (the
// default limits; embeddings against the recording's declared spaces, or the size their
// space has elsewhere in it): the first problem, naming the step.
Status CheckRecording(const EpisodeReader& reader, const Episode& episode, bool quiet) {
  const ValidationLimits limits;
  HIMM_RETURN_IF_ERROR(ValidateNewEpisode(episode, limits).WithContext("episode.json"));
  if (episode.ended()) {
    HIMM_RETURN_IF_ERROR(ValidateOutcome(episode.outcome, limits).WithContext("episode.json"));
  }
  std::map<std::string, uint32_t, std::less<>> dimensions;
  for (const EmbeddingSpace& s : reader.embedding_spaces()) dimensions[s.name] = s.dimension;
  auto note = [&](const Embedding& e) {
    if (!e.empty()) dimensions.try_emplace(e.space, static_cast<uint32_t>(e.values.size()));
  };
  const SpaceDimension dimension_of = [&](std::string_view space) -> std::optional<uint32_t> {
    const auto it = dimensions.find(space);
    if (it == dimensions.end()) return std::nullopt;
    return it->second;
  };
  Progress progress("check", reader.step_count());
  std::set<uint32_t> steps;
  for (size_t i = 0; i < reader.step_count(); ++i) {
    HIMM_ASSIGN_OR_RETURN(Observation obs, reader.LoadStep(i));
    const std::string where =
        "steps[" + std::to_string(i) + "] (step " + std::to_string(obs.step) + ")";
    if (!steps.insert(obs.step).second) {
      return Status::InvalidArgument(where + " repeats a step number");
    }
    obs.episode_id = episode.episode_id.empty() ? "check" : episode.episode_id;
    note(obs.global_embedding);
    for (const Region& r : obs.regions) note(r.embedding);
    HIMM_RETURN_IF_ERROR(ValidateObservation(obs, limits, dimension_of).WithContext(where));
    if (!quiet) progress.Update(i + 1);
  }
  if (!quiet) progress.Finish();
  return Status::Ok();
}

// What streaming a recording's steps did.
struct Streamed {
  size_t done = 0, stored = 0, duplicates = 0;  // answered; of them new, already stored
  double seconds = 0;
  Status failure;  // the first step refused (or unreadable); the rest were not sent
};

// Sends every step of `reader` as episode `id`, `window` in flight at once, with a progress
// bar unless `quiet`; stops sending at the first failure.
Streamed StreamSteps(const EpisodeReader& reader, client::Client& client, const std::string& id,
                     client::CallOptions call, size_t window, bool quiet) {
  const size_t total = reader.step_count();
  Progress progress("ingest " + id, total);
  Streamed out;
  const int64_t start = SystemClock().MonotonicNs();
  std::deque<std::pair<uint32_t, std::future<Result<IngestResult>>>> inflight;
  auto settle_one = [&] {
    auto [step, fut] = std::move(inflight.front());
    inflight.pop_front();
    auto r = fut.get();
    if (!r.ok()) {
      if (out.failure.ok()) out.failure = r.status().WithContext("step " + std::to_string(step));
    } else {
      (r->duplicate ? out.duplicates : out.stored)++;
    }
    ++out.done;
    if (!quiet) progress.Update(out.done);
  };
  for (size_t i = 0; i < total && out.failure.ok(); ++i) {
    auto obs = reader.LoadStep(i);
    if (!obs.ok()) {
      out.failure = obs.status();
      break;
    }
    obs->episode_id = id;
    const uint32_t step = obs->step;
    while (inflight.size() >= window) settle_one();
    inflight.emplace_back(step, client.IngestAsync(*obs, call));
  }
  while (!inflight.empty()) settle_one();
  if (!quiet) progress.Finish();
  out.seconds = static_cast<double>(SystemClock().MonotonicNs() - start) * 1e-9;
  return out;
}

class IngestCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("ingest", "Stream a recorded episode directory into himmd");
    app->add_option("DIR", dir_, "Recorded episode directory (with episode.json)")
        ->required()
        ->check(CLI::ExistingDirectory);
    app->add_option("--episode-id", episode_id_,
                    "Store under this id instead of the one in episode.json");
    app->add_option("--window", window_, "Observations in flight at once")
        ->check(CLI::Range(1, 1024));
    app->add_flag("--no-progress", quiet_, "Do not draw the progress bar");
    return app;
  }

  int Run(Context& ctx) override {
    auto reader = EpisodeReader::Open(dir_);
    if (!reader.ok()) return ctx.Fail(reader.status().WithContext("nothing was stored"));
    Episode episode = (*reader)->episode();
    if (!episode_id_.empty()) episode.episode_id = episode_id_;
    const bool ended = episode.ended();
    const Outcome outcome = episode.outcome;
    const int64_t end_ns = episode.end_ns;
    episode.end_ns = 0;  // opened now, ended after the steps
    episode.outcome = {};
    if (Status st = CheckRecording(**reader, episode, quiet_); !st.ok()) {
      return ctx.Fail(st.WithContext(dir_ + ": nothing was stored"));
    }

    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto begun = (*client)->BeginEpisode(episode, ctx.Call());
    if (!begun.ok()) return ctx.Fail(begun.status().WithContext("begin episode"));
    const std::string id = begun->episode_id;

    const size_t total = (*reader)->step_count();
    const Streamed sent = StreamSteps(**reader, **client, id, ctx.Call(), window_, quiet_);
    const size_t done = sent.done, stored = sent.stored, duplicates = sent.duplicates;
    const Status& failure = sent.failure;
    const double secs = sent.seconds;
    // What a failure left: the steps acknowledged, the episode open, and how to go on (the
    // stored steps come back as duplicates).
    auto left = [&](const Status& st) {
      return ctx.Fail(
          Status(st.code(), st.message() + "; " + std::to_string(stored + duplicates) + " of " +
                                std::to_string(total) + " steps are stored and episode " + id +
                                " is open: run `himmctl ingest " + dir_ +
                                (episode_id_.empty() ? "" : " --episode-id " + episode_id_) +
                                "` again to resume"));
    };
    if (!failure.ok()) return left(failure);

    bool end_duplicate = false;
    if (ended) {
      auto r = (*client)->EndEpisode(id, outcome, end_ns, ctx.Call());
      if (!r.ok()) return left(r.status().WithContext("end episode"));
      end_duplicate = *r;
    }
    const double rate = secs > 0 ? static_cast<double>(done) / secs : 0;
    std::ostringstream t;
    t << "episode " << id << (begun->duplicate ? " (already known)" : "") << ": " << stored
      << " observations stored, " << duplicates << " already stored, in " << secs << " s (" << rate
      << " obs/s)" << (ended ? ", ended" : ", left open") << "\n";
    return ctx.Print({{"episode_id", id},
                      {"episode_duplicate", begun->duplicate},
                      {"observations", done},
                      {"stored", stored},
                      {"duplicates", duplicates},
                      {"ended", ended},
                      {"end_duplicate", end_duplicate},
                      {"seconds", secs},
                      {"observations_per_second", rate}},
                     t.str());
  }

 private:
  std::string dir_, episode_id_;
  size_t window_ = 16;
  bool quiet_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeIngestCommand() { return std::make_unique<IngestCommand>(); }

}  // namespace himm::ctl
