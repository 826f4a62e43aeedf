#include "himm/server/store.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <iterator>
#include <map>
#include <set>
#include <thread>

#include "himm/server/memory_service.h"
#include "migrations.h"
#include "sqlite.h"
#include "store_backend.h"
#include "test_util.h"

namespace himm::server {
namespace store_test {
namespace {

using testing::SampleEpisode;
using testing::SampleObservation;

// The store on one backend (store_backend.h).
class StoreFixture : public ::testing::Test {
 protected:
  virtual std::string backend() const = 0;

  void SetUp() override {
    backend_ = std::make_unique<testing::StoreBackend>(backend());
    ASSERT_NO_FATAL_FAILURE(backend_->Start());
    Reopen();
  }

  StoreOptions Options() const { return backend_->Options(); }

  void Reopen() {
    store_.reset();
    auto s = Store::Open(Options());
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    store_ = std::move(s).value();
    const Status spaces = store_->vectors().RegisterSpaces({{"clip", 4, "client"}});
    ASSERT_TRUE(spaces.ok()) << spaces.ToString();
  }

 public:
  int64_t Count(const std::string& sql) const { return backend_->Count(sql); }

 protected:
  std::unique_ptr<testing::StoreBackend> backend_;
  std::unique_ptr<Store> store_;
};

// What holds on both backends.
class StoreTest : public StoreFixture, public ::testing::WithParamInterface<std::string> {
 protected:
  std::string backend() const override { return GetParam(); }
};

INSTANTIATE_TEST_SUITE_P(Backends, StoreTest, testing::StoreBackends(), testing::StoreBackendName);

// What holds on SQLite alone: its file, its lock, its WAL, its upgrades from older schemas.
class SqliteStoreTest : public StoreFixture {
 protected:
  std::string backend() const override { return "sqlite"; }
};

TEST_P(StoreTest, BeginIsIdempotentAndDetectsConflicts) {
  auto a = store_->episodes().BeginEpisode(SampleEpisode("ep-1"));
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_FALSE(a->duplicate);
  auto again = store_->episodes().BeginEpisode(SampleEpisode("ep-1"));
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->duplicate);
  auto other = SampleEpisode("ep-1");
  other.instruction = "something else";
  EXPECT_EQ(store_->episodes().BeginEpisode(other).status().code(), Code::kAlreadyExists);
  auto fresh = SampleEpisode("");
  auto generated = store_->episodes().BeginEpisode(fresh);
  ASSERT_TRUE(generated.ok());
  EXPECT_EQ(generated->episode_id.rfind("ep-", 0), 0u);
}

TEST_P(StoreTest, IngestStoresOnceAndRoundTrips) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  auto obs = SampleObservation("ep-1", 3);
  obs.global_embedding = {"clip", {1, 2, 3, 4}};
  auto first = store_->episodes().PutObservation(obs);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_FALSE(first->duplicate);
  auto second = store_->episodes().PutObservation(obs);
  ASSERT_TRUE(second.ok());
  EXPECT_TRUE(second->duplicate);
  EXPECT_EQ(second->observation_id, first->observation_id);
  auto changed = obs;
  changed.pose.position.x() += 1;
  EXPECT_EQ(store_->episodes().PutObservation(changed).status().code(), Code::kAlreadyExists);

  auto got = store_->episodes().GetObservation("ep-1", 3, true, false);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  const Observation& o = got->observation;
  EXPECT_EQ(got->observation_id, first->observation_id);
  EXPECT_EQ(o.pose.position, obs.pose.position);
  EXPECT_EQ(o.pose.orientation.coeffs(), obs.pose.orientation.coeffs());
  EXPECT_EQ(o.rgb.data, obs.rgb.data);
  EXPECT_EQ(o.depth.data, obs.depth.data);
  EXPECT_EQ(o.global_embedding.values, obs.global_embedding.values);
  ASSERT_EQ(o.regions.size(), 1u);
  EXPECT_EQ(o.regions[0].label, "chair");
  EXPECT_EQ(o.regions[0].box_3d->max, obs.regions[0].box_3d->max);
  EXPECT_EQ(o.decision_log, obs.decision_log);
  EXPECT_EQ(o.cognitive_state, CognitiveState::kExploration);

  auto light = store_->episodes().GetObservation("ep-1", 3, false, false);
  ASSERT_TRUE(light.ok());
  EXPECT_TRUE(light->observation.rgb.data.empty());
  EXPECT_EQ(light->observation.rgb.encoding, ImageEncoding::kJpeg);
  EXPECT_EQ(store_->episodes().GetEpisode("ep-1")->observation_count, 1u);
}

TEST_P(StoreTest, IngestRefusesUnknownAndEndedEpisodes) {
  EXPECT_EQ(store_->episodes().PutObservation(SampleObservation("nope", 0)).status().code(),
            Code::kNotFound);
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  auto obs = SampleObservation("ep-1", 0);
  ASSERT_TRUE(store_->episodes().PutObservation(obs).ok());
  auto ended = store_->episodes().EndEpisode("ep-1", 0, {Success::kYes, true, "kitchen", 3.5});
  ASSERT_TRUE(ended.ok());
  EXPECT_FALSE(*ended);
  EXPECT_EQ(store_->episodes().PutObservation(SampleObservation("ep-1", 1)).status().code(),
            Code::kFailedPrecondition);
  // A late re-send of an acknowledged step is still a duplicate, not an error.
  auto resent = store_->episodes().PutObservation(obs);
  ASSERT_TRUE(resent.ok());
  EXPECT_TRUE(resent->duplicate);
  EXPECT_TRUE(*store_->episodes().EndEpisode("ep-1", 0, {Success::kYes, true, "kitchen", 3.5}));
  EXPECT_EQ(
      store_->episodes().EndEpisode("ep-1", 0, {Success::kNo, false, "garage", 1}).status().code(),
      Code::kFailedPrecondition);
  EXPECT_EQ(store_->episodes().EndEpisode("nope", 0, {}).status().code(), Code::kNotFound);
  auto e = store_->episodes().GetEpisode("ep-1");
  EXPECT_TRUE(e->ended());
  EXPECT_EQ(e->outcome.answer, "kitchen");
}

// The store stamps episodes the client left unstamped with its clock; the time filters then
// select by those stamps.
TEST_P(StoreTest, ServerStampsFollowTheInjectedClockAndTheTimeFiltersUseThem) {
  store_.reset();
  testing::FakeClock clock;
  auto opened = Store::Open(Options(), clock);
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  std::unique_ptr<Store> store = std::move(opened).value();
  const int64_t t0 = clock.NowNs();
  for (int i = 0; i < 4; ++i) {
    auto e = SampleEpisode("ep-t" + std::to_string(i));
    e.start_ns = 0;  // the server's clock decides
    ASSERT_TRUE(store->episodes().BeginEpisode(e).ok());
    clock.Advance(60'000'000'000);  // a minute between starts
  }
  ASSERT_TRUE(store->episodes().EndEpisode("ep-t0", 0, {Success::kUnknown, true, "", 1}).ok());
  EXPECT_EQ(store->episodes().GetEpisode("ep-t0")->start_ns, t0);
  EXPECT_EQ(store->episodes().GetEpisode("ep-t0")->end_ns, t0 + 4 * 60'000'000'000);
  EXPECT_EQ(store->episodes().GetEpisode("ep-t3")->start_ns, t0 + 3 * 60'000'000'000);

  EpisodeFilter middle;  // started after the first minute, before the third
  middle.started_after_ns = t0 + 30'000'000'000;
  middle.started_before_ns = t0 + 150'000'000'000;
  auto page = store->episodes().ListEpisodes(middle);
  ASSERT_TRUE(page.ok()) << page.status().ToString();
  std::vector<std::string> ids;
  for (const auto& e : page->episodes) ids.push_back(e.episode_id);
  EXPECT_EQ(ids, (std::vector<std::string>{"ep-t2", "ep-t1"}));
}

TEST_P(StoreTest, ServiceUptimeAndQueuesComeFromTheInjectedClockAndStore) {
  testing::FakeClock clock;
  MemoryService service(*store_, ValidationLimits{}, {}, {}, clock);
  clock.Advance(90'500'000'000);
  auto info = service.ServerStatus(/*check_integrity=*/true);
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_DOUBLE_EQ(info->uptime_s, 90.5);
  EXPECT_EQ(info->integrity, "ok");
  ASSERT_EQ(info->queues.size(), 3u);  // the DDS edge adds "requests" in front
  EXPECT_EQ(info->queues[0].name, "store_writes");
  EXPECT_GT(info->queues[0].capacity, 0u);
  EXPECT_EQ(info->queues[1].name, "map_updates");
  EXPECT_EQ(info->queues[2].name, "index_pending");
}

TEST_P(StoreTest, ListFiltersAndPages) {
  for (int i = 0; i < 7; ++i) {
    auto e = SampleEpisode("ep-" + std::to_string(i), i % 2 ? "env-odd" : "env-even",
                           i < 3 ? "r1" : "r2");
    e.start_ns = 1000 + i;
    e.split = i == 6 ? Split::kTest : Split::kTrain;
    ASSERT_TRUE(store_->episodes().BeginEpisode(e).ok());
  }
  EpisodeFilter f;
  f.page_size = 3;
  std::vector<std::string> seen;
  do {
    auto page = store_->episodes().ListEpisodes(f);
    ASSERT_TRUE(page.ok()) << page.status().ToString();
    for (const auto& e : page->episodes) seen.push_back(e.episode_id);
    f.page_token = page->next_page_token;
  } while (!f.page_token.empty());
  EXPECT_EQ(seen,
            (std::vector<std::string>{"ep-6", "ep-5", "ep-4", "ep-3", "ep-2", "ep-1", "ep-0"}));
  EXPECT_TRUE(store_->episodes().ListEpisodes({})->episodes[0].ground_truth_trajectory.empty());
  EXPECT_EQ(store_->episodes().GetEpisode("ep-0")->ground_truth_trajectory.size(), 3u);

  EpisodeFilter odd;
  odd.environment_id = "env-odd";
  EXPECT_EQ(store_->episodes().ListEpisodes(odd)->episodes.size(), 3u);
  EpisodeFilter robot;
  robot.robot_id = "r1";
  EXPECT_EQ(store_->episodes().ListEpisodes(robot)->episodes.size(), 3u);
  EpisodeFilter test;
  test.split = Split::kTest;
  ASSERT_EQ(store_->episodes().ListEpisodes(test)->episodes.size(), 1u);
  EpisodeFilter range;
  range.started_after_ns = 1002;
  range.started_before_ns = 1005;
  EXPECT_EQ(store_->episodes().ListEpisodes(range)->episodes.size(), 2u);
  EpisodeFilter bad;
  bad.page_token = "garbage";
  EXPECT_EQ(store_->episodes().ListEpisodes(bad).status().code(), Code::kInvalidArgument);
}

TEST_P(StoreTest, DeleteRemovesEverythingOfTheEpisode) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-2")).ok());
  for (uint32_t s = 0; s < 3; ++s)
    ASSERT_TRUE(store_->episodes().PutObservation(SampleObservation("ep-1", s)).ok());
  ASSERT_TRUE(store_->episodes().PutObservation(SampleObservation("ep-2", 0)).ok());
  auto n = store_->episodes().DeleteEpisode("ep-1");
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3u);
  EXPECT_EQ(store_->episodes().GetEpisode("ep-1").status().code(), Code::kNotFound);
  EXPECT_EQ(store_->episodes().GetObservation("ep-1", 0, false, false).status().code(),
            Code::kNotFound);
  EXPECT_EQ(store_->episodes().DeleteEpisode("ep-1").status().code(), Code::kNotFound);
  auto stats = store_->Stats();
  EXPECT_EQ(stats->episodes, 1u);
  EXPECT_EQ(stats->observations, 1u);
  // No orphans left behind by the cascade.
  store_.reset();
  for (const char* table : {"observations", "observation_images", "regions"}) {
    EXPECT_EQ(Count(std::string("SELECT COUNT(*) FROM ") + table), 1) << table;
  }
}

TEST_P(StoreTest, CursorWalksSparseSteps) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  for (uint32_t s : {2u, 5u, 9u})
    ASSERT_TRUE(store_->episodes().PutObservation(SampleObservation("ep-1", s)).ok());
  std::vector<uint32_t> steps;
  uint32_t next = 0;
  while (true) {
    auto o = store_->episodes().GetObservation("ep-1", next, false, true);
    if (!o.ok()) {
      EXPECT_EQ(o.status().code(), Code::kNotFound);
      break;
    }
    steps.push_back(o->observation.step);
    next = o->observation.step + 1;
  }
  EXPECT_EQ(steps, (std::vector<uint32_t>{2, 5, 9}));
  EXPECT_NE(store_->episodes()
                .GetObservation("ep-1", 3, false, false)
                .status()
                .message()
                .find("has no step 3"),
            std::string::npos);
}

TEST_P(StoreTest, SurvivesReopen) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  ASSERT_TRUE(store_->episodes().PutObservation(SampleObservation("ep-1", 0)).ok());
  Reopen();
  EXPECT_EQ(store_->episodes().GetEpisode("ep-1")->observation_count, 1u);
  EXPECT_EQ(store_->Stats()->observations, 1u);
  EXPECT_EQ(*store_->IntegrityCheck(), "ok");
}

TEST_F(SqliteStoreTest, SurvivesReopenAndRefusesASecondOwner) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  ASSERT_TRUE(store_->episodes().PutObservation(SampleObservation("ep-1", 0)).ok());
  auto second = Store::Open(Options());
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(second.status().message().find("in use by another himmd"), std::string::npos);
  Reopen();
  EXPECT_EQ(store_->episodes().GetEpisode("ep-1")->observation_count, 1u);
  EXPECT_EQ(*store_->IntegrityCheck(), "ok");
}

TEST_P(StoreTest, RefusesToChangeASpaceDimension) {
  EXPECT_EQ(store_->vectors().SpaceDimension("clip"), 4u);
  EXPECT_EQ(store_->vectors().RegisterSpaces({{"clip", 8, ""}}).code(), Code::kFailedPrecondition);
  EXPECT_TRUE(store_->vectors().RegisterSpaces({{"text", 16, "builtin"}}).ok());
  EXPECT_EQ(store_->vectors().SpaceDimension("text"), 16u);
}

TEST_P(StoreTest, ConcurrentWritersAreGroupCommitted) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      for (uint32_t s = 0; s < 25; ++s) {
        if (store_->episodes().PutObservation(SampleObservation("ep-1", t * 100 + s, 16, 12)).ok())
          ++ok;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(ok.load(), 200);
  EXPECT_EQ(store_->episodes().GetEpisode("ep-1")->observation_count, 200u);
}

TEST_F(SqliteStoreTest, CloseCheckpointsTheWal) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  ASSERT_TRUE(store_->Close().ok());
  std::error_code ec;
  const auto wal = std::filesystem::file_size(backend_->dir().file("himm.db-wal"), ec);
  EXPECT_TRUE(ec || wal == 0) << "WAL still holds " << wal << " bytes";
}

// Semantic memory's rows: rules with their sources, merges that add support, retrievals
// counted, an extraction recorded once, deletions.
TEST_P(StoreTest, RulesAreStoredMergedCountedAndDeleted) {
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-1")).ok());
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-2")).ok());
  auto rule = [](const std::string& id, const std::string& key, const std::string& category) {
    Rule r;
    r.rule_id = id;
    r.key = key;
    r.form = RuleForm::kSituationSuggestion;
    r.when = "the kitchen is dark";
    r.then = "switch on the light";
    r.category = category;
    r.question = "where is the kettle?";
    r.question_embedding = {"clip", {0.5f, 0.5f, 0.5f, 0.5f}};
    r.sources = {{"ep-1", {2, 5}}};
    return r;
  };
  ExtractionRecord record;
  record.episode_id = "ep-1";
  record.extractor = "builtin";
  record.threshold = 0.25;
  record.outcome = "in_range";
  record.deviations = {2, 5};
  record.pseudocode = "def find(): ...";
  record.rules_added = 2;
  RuleStore& rules = store_->rules();
  ASSERT_TRUE(rules
                  .ApplyRules({{rule("rule-a", "select_frontier", "object localization"), false},
                               {rule("rule-b", "verify", "attribute recognition"), false}},
                              record)
                  .ok());
  auto stored = rules.GetExtraction("ep-1");
  ASSERT_TRUE(stored.ok() && stored->has_value()) << stored.status().ToString();
  EXPECT_GT((*stored)->extracted_ns, 0) << "stamped by the store";
  record.extracted_ns = (*stored)->extracted_ns;
  EXPECT_EQ(**stored, record);
  EXPECT_EQ(*rules.GetExtraction("ep-2"), std::nullopt);

  Rule merge;
  merge.rule_id = "rule-a";
  merge.sources = {{"ep-2", {7}}};
  ASSERT_TRUE(rules.ApplyRules({{merge, true}}, std::nullopt).ok());
  ASSERT_TRUE(rules.ApplyRules({{merge, true}}, std::nullopt).ok());  // the same source again
  Rule unknown = merge;
  unknown.rule_id = "rule-z";
  EXPECT_EQ(rules.ApplyRules({{unknown, true}}, std::nullopt).code(), Code::kNotFound);
  ASSERT_TRUE(rules.CountRetrievals({"rule-a", "rule-a", "rule-b"}).ok());

  auto a = rules.GetRule("rule-a");
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->support, 2u);
  EXPECT_EQ(a->retrieved, 2u);
  EXPECT_EQ(a->form, RuleForm::kSituationSuggestion);
  EXPECT_EQ(a->when, "the kitchen is dark");
  EXPECT_EQ(a->question_embedding, (Embedding{"clip", {0.5f, 0.5f, 0.5f, 0.5f}}));
  EXPECT_EQ(a->sources, (std::vector<RuleSource>{{"ep-1", {2, 5}}, {"ep-2", {7}}}));
  EXPECT_EQ(rules.ListRules("attribute recognition", "")->size(), 1u);
  EXPECT_EQ(rules.ListRules("", "select_frontier")->size(), 1u);
  EXPECT_EQ(rules.ListRules("", "")->size(), 2u);
  EXPECT_TRUE(*rules.DeleteRule("rule-b"));
  EXPECT_FALSE(*rules.DeleteRule("rule-b"));
  EXPECT_EQ(rules.GetRule("rule-b").status().code(), Code::kNotFound);
  EXPECT_EQ(*store_->IntegrityCheck(), "ok");
}

// What ServerStatus reports, against a count of the rows themselves.
void ExpectTotalsAgreeWithTheRows(const StoreFixture& f, Store& store, const char* when) {
  auto stats = store.Stats();
  ASSERT_TRUE(stats.ok()) << stats.status().ToString();
  EXPECT_EQ(stats->episodes, static_cast<uint64_t>(f.Count("SELECT COUNT(*) FROM episodes")))
      << when;
  EXPECT_EQ(stats->open_episodes,
            static_cast<uint64_t>(f.Count("SELECT COUNT(*) FROM episodes WHERE end_ns = 0")))
      << when;
  EXPECT_EQ(stats->observations,
            static_cast<uint64_t>(f.Count("SELECT COUNT(*) FROM observations")))
      << when;
}

// Every kind of episode write, with the totals checked against the rows after each.
void WriteEveryKind(const StoreFixture& f, Store& store) {
  EpisodeStore& e = store.episodes();
  for (const char* id : {"ep-1", "ep-2", "ep-3"})
    ASSERT_TRUE(e.BeginEpisode(SampleEpisode(id)).ok());
  ASSERT_TRUE(e.BeginEpisode(SampleEpisode("ep-1")).ok());  // a duplicate begin
  ExpectTotalsAgreeWithTheRows(f, store, "after the begins");
  for (uint32_t step = 0; step < 5; ++step) {
    ASSERT_TRUE(e.PutObservation(SampleObservation("ep-1", step)).ok());
    ASSERT_TRUE(e.PutObservation(SampleObservation("ep-2", step)).ok());
  }
  ASSERT_TRUE(e.PutObservation(SampleObservation("ep-1", 0)).ok());   // a duplicate
  EXPECT_FALSE(e.PutObservation(SampleObservation("nope", 0)).ok());  // rolled back alone
  ExpectTotalsAgreeWithTheRows(f, store, "after ingest");
  ASSERT_TRUE(e.EndEpisode("ep-2", 0, {}).ok());
  ASSERT_TRUE(e.EndEpisode("ep-2", 0, {}).ok());  // ended twice
  ExpectTotalsAgreeWithTheRows(f, store, "after the end");
  ASSERT_TRUE(e.DeleteEpisode("ep-1").ok());
  ASSERT_TRUE(e.DeleteEpisode("ep-2").ok());
  ExpectTotalsAgreeWithTheRows(f, store, "after the deletions");
  EXPECT_EQ(store.Stats()->episodes, 1u);
  EXPECT_EQ(store.Stats()->observations, 0u);
}

TEST_P(StoreTest, TheTotalsAgreeWithTheRowsAfterEveryKindOfWrite) {
  WriteEveryKind(*this, *store_);
}

TEST_F(SqliteStoreTest, TheTotalsAgreeWithTheRowsAfterEveryKindOfWriteAndAnUpgrade) {
  const std::string path = backend_->dir().file("himm.db");
  WriteEveryKind(*this, *store_);
  EpisodeStore& e = store_->episodes();

  // A database of schema version 3 (no totals) gets them from its rows when it is opened.
  ASSERT_TRUE(e.PutObservation(SampleObservation("ep-3", 0)).ok());
  store_.reset();
  {
    auto conn = SqliteConnection::Open(path, false, 1000, "FULL");
    ASSERT_TRUE(conn.ok());
    ASSERT_TRUE(
        (*conn)
            ->Exec("DROP TRIGGER episode_totals_insert; DROP TRIGGER episode_totals_delete; "
                   "DROP TRIGGER episode_totals_update; DROP TABLE episode_totals; "
                   "DROP TABLE object_absences; DROP TABLE object_sightings; "
                   "DROP TABLE objects; ALTER TABLE episodes DROP COLUMN reported_done; "
                   "ALTER TABLE maps DROP COLUMN last_step; "
                   "ALTER TABLE maps DROP COLUMN step_ordered; "
                   "ALTER TABLE regions DROP COLUMN source; PRAGMA user_version = 3")
            .ok());
  }
  Reopen();
  ExpectTotalsAgreeWithTheRows(*this, *store_, "after the upgrade");
  EXPECT_EQ(store_->Stats()->observations, 1u);
}

// An outcome keeps its judged success (yes, no, unknown) apart from the robot's report, and
// a database of schema version 6, whose success column held the report, keeps that as the
// report with success unknown: nothing judged it.
TEST_F(SqliteStoreTest, OutcomesKeepTheJudgedSuccessApartFromTheReportAcrossTheUpgrade) {
  const std::string path = backend_->dir().file("himm.db");
  EpisodeStore& e = store_->episodes();
  const std::vector<std::pair<std::string, Outcome>> ended = {
      {"ep-yes", {Success::kYes, true, "red", 3}},
      {"ep-no", {Success::kNo, true, "blue", 4}},
      {"ep-unknown", {Success::kUnknown, true, "", 5}},
      {"ep-gave-up", {Success::kNo, false, "", 6}}};
  for (const auto& [id, outcome] : ended) {
    ASSERT_TRUE(e.BeginEpisode(SampleEpisode(id)).ok());
    ASSERT_TRUE(e.EndEpisode(id, 0, outcome).ok());
    EXPECT_TRUE(*e.EndEpisode(id, 0, outcome)) << "the same outcome again is a duplicate";
    Outcome other = outcome;
    other.success = outcome.success == Success::kYes ? Success::kNo : Success::kYes;
    EXPECT_EQ(e.EndEpisode(id, 0, other).status().code(), Code::kFailedPrecondition) << id;
  }
  ASSERT_TRUE(e.BeginEpisode(SampleEpisode("ep-open")).ok());
  for (const auto& [id, outcome] : ended) {
    auto got = e.GetEpisode(id);
    ASSERT_TRUE(got.ok());
    EXPECT_EQ(got->outcome, outcome) << id;
  }
  EXPECT_EQ(e.GetEpisode("ep-open")->outcome.success, Success::kUnknown);

  // Back to version 6: one success column, which held whether the robot stopped.
  store_.reset();
  {
    auto conn = SqliteConnection::Open(path, false, 1000, "FULL");
    ASSERT_TRUE(conn.ok());
    ASSERT_TRUE((*conn)
                    ->Exec("UPDATE episodes SET success = reported_done; "
                           "ALTER TABLE episodes DROP COLUMN reported_done; "
                           "ALTER TABLE maps DROP COLUMN last_step; "
                           "ALTER TABLE maps DROP COLUMN step_ordered; "
                           "ALTER TABLE regions DROP COLUMN source; "
                           "PRAGMA user_version = 6")
                    .ok());
  }
  Reopen();
  for (const auto& [id, outcome] : ended) {
    auto got = store_->episodes().GetEpisode(id);
    ASSERT_TRUE(got.ok());
    EXPECT_EQ(got->outcome.success, Success::kUnknown) << id;
    EXPECT_EQ(got->outcome.reported_done, outcome.reported_done) << id;
    EXPECT_EQ(got->outcome.answer, outcome.answer) << id;
  }
}

// A store written before text was checked at the edge may hold text that is not UTF-8: a
// rule imported with the bytes ff fe made every read of the rules fail, across restarts.
// Opening such a store mends what it can (bad bytes become U+FFFD); a rule whose body does
// not parse at all is skipped by reads and named by the integrity check until deleted.
TEST_F(SqliteStoreTest, TextThatIsNotUtf8IsRepairedOrSkippedNeverFatal) {
  const std::string path = backend_->dir().file("himm.db");
  ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-text")).ok());
  ASSERT_TRUE(store_->episodes().PutObservation(SampleObservation("ep-text", 0)).ok());
  std::vector<RuleWrite> writes;
  for (const char* id : {"rule-a", "rule-b", "rule-c"}) {
    Rule r;
    r.rule_id = id;
    r.key = "find";
    r.when = "a sofa";
    r.then = "look left";
    r.question = "where is the sofa?";
    r.question_embedding = {"clip", {1, 0, 0, 0}};
    writes.push_back({r, false});
  }
  ASSERT_TRUE(store_->rules().ApplyRules(writes, std::nullopt).ok());
  store_.reset();
  auto inject = [&](int user_version) {
    auto conn = SqliteConnection::Open(path, false, 1000, "FULL");
    ASSERT_TRUE(conn.ok());
    // RuleBody {when: ff fe " sofa", then: "x"}; a body that is no protobuf; StepLog "a\xffb".
    ASSERT_TRUE((*conn)
                    ->Exec("UPDATE episodes SET instruction = CAST(X'57686174fffe' AS TEXT); "
                           "UPDATE rules SET body = X'0a07fffe20736f6661120178' "
                           "WHERE uid = 'rule-a'; "
                           "UPDATE rules SET body = X'ff' WHERE uid = 'rule-b'; "
                           "UPDATE observations SET log = X'0a0361ff62'; " +
                           // the column of version 10, gone as it was before it
                           std::string(user_version < 10 ? "ALTER TABLE regions DROP COLUMN "
                                                           "source; "
                                                         : "") +
                           "PRAGMA user_version = " + std::to_string(user_version))
                    .ok());
  };
  inject(8);
  Reopen();
  EXPECT_EQ(store_->episodes().GetEpisode("ep-text")->instruction, "What\uFFFD\uFFFD");
  auto obs = store_->episodes().GetObservation("ep-text", 0, false, false);
  ASSERT_TRUE(obs.ok()) << obs.status().ToString();
  EXPECT_EQ(obs->observation.decision_log,
            "a\uFFFD"
            "b");
  auto rules = store_->rules().ListRules("", "");
  ASSERT_TRUE(rules.ok()) << rules.status().ToString();
  ASSERT_EQ(rules->size(), 2u) << "rule-b is skipped, the others read";
  EXPECT_EQ((*rules)[0].rule_id, "rule-a");
  EXPECT_EQ((*rules)[0].when, "\uFFFD\uFFFD sofa");
  EXPECT_EQ((*rules)[1].rule_id, "rule-c");
  EXPECT_EQ(store_->rules().GetRule("rule-b").status().code(), Code::kDataLoss);
  auto check = store_->IntegrityCheck();
  ASSERT_TRUE(check.ok());
  EXPECT_EQ(*check, "rules.body of 'rule-b' does not parse (reads skip it)");
  EXPECT_TRUE(*store_->rules().DeleteRule("rule-b"));
  EXPECT_EQ(*store_->IntegrityCheck(), "ok");

  // Written into a store of this version (nothing repairs it at the next start): the check
  // finds it, and reads still do not fail.
  store_.reset();
  inject(LatestSchemaVersion());
  Reopen();
  const std::string found = *store_->IntegrityCheck();
  EXPECT_NE(found.find("episodes.instruction: 1 value is not UTF-8 or holds NUL"),
            std::string::npos)
      << found;
  EXPECT_NE(found.find("rules.body of 'rule-a' does not parse"), std::string::npos) << found;
  EXPECT_NE(found.find("observations.log of '1' does not parse"), std::string::npos) << found;
  auto left = store_->rules().ListRules("", "");
  ASSERT_TRUE(left.ok()) << left.status().ToString();
  ASSERT_EQ(left->size(), 1u);
  EXPECT_EQ((*left)[0].rule_id, "rule-c");
}

// What only PostgreSQL has: a connection string, a server that may go away and come back.
class PostgresStoreTest : public StoreFixture {
 protected:
  std::string backend() const override { return "postgresql"; }
};

TEST_F(PostgresStoreTest, AConnectionStringWithAPasswordOrNoServerIsRefusedClearly) {
  StoreOptions o = Options();
  o.postgresql += " password=hunter2";
  auto with_password = Store::Open(o);
  ASSERT_FALSE(with_password.ok());
  EXPECT_EQ(with_password.status().code(), Code::kInvalidArgument);
  EXPECT_NE(with_password.status().message().find("passfile"), std::string::npos);
  EXPECT_EQ(with_password.status().message().find("hunter2"), std::string::npos);

  o.postgresql = "host='unterminated";
  EXPECT_EQ(Store::Open(o).status().code(), Code::kInvalidArgument);

  o.postgresql = "host=" + backend_->dir().file("no-server") + " port=1 connect_timeout=2";
  auto nobody = Store::Open(o);
  ASSERT_FALSE(nobody.ok());
  EXPECT_EQ(nobody.status().code(), Code::kUnavailable) << nobody.status().ToString();
}

// The server dies under the store and comes back: writes meanwhile fail UNAVAILABLE (a
// client retries them), the store reconnects by itself, and everything acknowledged before
// is there.
TEST_F(PostgresStoreTest, TheStoreReconnectsAfterTheServerCameBack) {
  EpisodeStore& e = store_->episodes();
  ASSERT_TRUE(e.BeginEpisode(SampleEpisode("ep-1")).ok());
  for (uint32_t s = 0; s < 5; ++s) ASSERT_TRUE(e.PutObservation(SampleObservation("ep-1", s)).ok());
  backend_->postgres().Kill();
  const auto down = e.PutObservation(SampleObservation("ep-1", 5));
  EXPECT_EQ(down.status().code(), Code::kUnavailable) << down.status().ToString();
  EXPECT_EQ(e.GetEpisode("ep-1").status().code(), Code::kUnavailable);
  ASSERT_TRUE(backend_->postgres().Restart().ok());
  auto again = e.PutObservation(SampleObservation("ep-1", 5));
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  auto episode = e.GetEpisode("ep-1");
  ASSERT_TRUE(episode.ok()) << episode.status().ToString();
  EXPECT_EQ(episode->observation_count, 6u);
  for (uint32_t s = 0; s < 6; ++s) {
    EXPECT_TRUE(e.GetObservation("ep-1", s, true, false).ok()) << "step " << s;
  }
  EXPECT_EQ(*store_->IntegrityCheck(), "ok");
}

// Every table and column of a table's rows, as "table.column TYPE [NOT NULL]" with the type
// in SQLite's words, read by `sql` (rows: table, column, type, not-null) on `c`.
std::set<std::string> Columns(Connection& c, const std::string& sql) {
  std::set<std::string> out;
  auto st = c.Prepare(sql);
  EXPECT_TRUE(st.ok()) << st.status().ToString();
  if (!st.ok()) return out;
  static const std::map<std::string, std::string> kSqliteType = {
      {"bigint", "INTEGER"}, {"double precision", "REAL"}, {"text", "TEXT"}, {"bytea", "BLOB"}};
  while (true) {
    auto row = (*st)->Step();
    EXPECT_TRUE(row.ok()) << row.status().ToString();
    if (!row.ok() || !*row) break;
    std::string type = (*st)->Text(2);
    if (const auto it = kSqliteType.find(type); it != kSqliteType.end()) type = it->second;
    out.insert((*st)->Text(0) + "." + (*st)->Text(1) + " " + type +
               ((*st)->Int(3) != 0 ? " NOT NULL" : ""));
  }
  (*st)->Reset();
  return out;
}

// The two schemas are declared apart (migrations.cc): they hold the same tables, columns,
// types (in each engine's words) and NOT NULL constraints.
TEST(StoreSchemaTest, SqliteAndPostgresqlHoldTheSameTablesAndColumns) {
  testing::StoreBackend sqlite("sqlite"), postgres("postgresql");
  ASSERT_NO_FATAL_FAILURE(postgres.Start());
  for (const auto* b : {&sqlite, &postgres}) {
    auto store = Store::Open(b->Options());
    ASSERT_TRUE(store.ok()) << b->name() << ": " << store.status().ToString();
  }
  auto lite = sqlite.Connect();
  auto pg = postgres.Connect();
  ASSERT_TRUE(lite && pg);
  const auto sqlite_columns =
      Columns(*lite,
              "SELECT m.name, p.name, upper(p.type), p.\"notnull\" OR p.pk > 0 "
              "FROM sqlite_schema AS m JOIN pragma_table_info(m.name) "
              "AS p WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' ORDER BY 1, 2");
  const auto pg_columns =
      Columns(*pg,
              "SELECT table_name::text, column_name::text, data_type::text, "
              "CASE WHEN is_nullable = 'NO' THEN 1 ELSE 0 END FROM information_schema.columns "
              "WHERE table_schema = "
              "current_schema() AND table_name <> 'schema_version' ORDER BY 1, 2");
  EXPECT_GT(sqlite_columns.size(), 100u);
  std::vector<std::string> only_sqlite, only_pg;
  std::set_difference(sqlite_columns.begin(), sqlite_columns.end(), pg_columns.begin(),
                      pg_columns.end(), std::back_inserter(only_sqlite));
  std::set_difference(pg_columns.begin(), pg_columns.end(), sqlite_columns.begin(),
                      sqlite_columns.end(), std::back_inserter(only_pg));
  EXPECT_EQ(only_sqlite, std::vector<std::string>{});
  EXPECT_EQ(only_pg, std::vector<std::string>{});
}

class MigrationTest : public ::testing::Test {
 protected:
  testing::TempDir tmp_;
};

TEST_F(MigrationTest, FreshDatabaseReachesTheLatestVersionOnce) {
  auto conn = SqliteConnection::Open(tmp_.file("m.db"), true, 1000, "FULL");
  ASSERT_TRUE(conn.ok());
  EXPECT_EQ(*SchemaVersion(**conn), 0);
  ASSERT_TRUE(Migrate(**conn).ok());
  EXPECT_EQ(*SchemaVersion(**conn), LatestSchemaVersion());
  ASSERT_TRUE(Migrate(**conn).ok());  // nothing left to do
  EXPECT_EQ(*SchemaVersion(**conn), LatestSchemaVersion());
}

TEST_F(MigrationTest, RefusesADatabaseFromTheFuture) {
  auto conn = SqliteConnection::Open(tmp_.file("m.db"), true, 1000, "FULL");
  ASSERT_TRUE((*conn)->Exec("PRAGMA user_version = 999").ok());
  const Status st = Migrate(**conn);
  EXPECT_EQ(st.code(), Code::kFailedPrecondition);
  EXPECT_NE(st.message().find("newer than this himmd"), std::string::npos);
}

TEST_F(MigrationTest, AFailedMigrationLeavesTheVersionUntouched) {
  auto conn = SqliteConnection::Open(tmp_.file("m.db"), true, 1000, "FULL");
  // A table in the way makes migration 1 fail half-way; it must roll back whole.
  ASSERT_TRUE((*conn)->Exec("CREATE TABLE episodes (x)").ok());
  EXPECT_FALSE(Migrate(**conn).ok());
  EXPECT_EQ(*SchemaVersion(**conn), 0);
  auto st = (*conn)->Prepare("SELECT COUNT(*) FROM sqlite_master WHERE name = 'embedding_spaces'");
  ASSERT_TRUE(st.ok());
  ASSERT_TRUE(*(*st)->Step());
  EXPECT_EQ((*st)->Int(0), 0);
  (*st)->Reset();
}

TEST_F(MigrationTest, AFailedBindIsReportedByTheStepNotLost) {
  auto conn = SqliteConnection::Open(tmp_.file("b.db"), true, 1000, "FULL");
  ASSERT_TRUE(conn.ok());
  ASSERT_TRUE((*conn)->Exec("CREATE TABLE t (a, b)").ok());
  auto st = (*conn)->Prepare("INSERT INTO t VALUES (?, ?)");
  ASSERT_TRUE(st.ok());
  // Parameter 3 does not exist: SQLITE_RANGE, which the insert must not step past.
  const Status run = (*st)->Bind(1, int64_t{1}).Bind(3, int64_t{2}).Run();
  EXPECT_EQ(run.code(), Code::kInternal);
  EXPECT_NE(run.message().find("cannot bind parameter 3"), std::string::npos) << run.message();
  auto count = (*conn)->Prepare("SELECT COUNT(*) FROM t");
  ASSERT_TRUE(count.ok());
  ASSERT_TRUE(*(*count)->Step());
  EXPECT_EQ((*count)->Int(0), 0);
  (*count)->Reset();
  // After the reset the statement is usable again.
  auto again = (*conn)->Prepare("INSERT INTO t VALUES (?, ?)");
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE((*again)->Bind(1, int64_t{1}).Bind(2, int64_t{2}).Run().ok());
}

}  // namespace
}  // namespace store_test
}  // namespace himm::server

namespace himm::server {
namespace store_test {
namespace {

// An online backup while a writer goes on: the copy is one consistent moment (its count of
// observations matches its episodes' counters, and lies between the store's before and after),
// passes its check, is one file (no WAL beside it), and opens as a store of its own.
TEST_F(SqliteStoreTest, ABackupWhileWritingIsConsistentAndOpensAsAStore) {
  for (int e = 0; e < 4; ++e) {
    ASSERT_TRUE(store_->episodes().BeginEpisode(SampleEpisode("ep-" + std::to_string(e))).ok());
  }
  std::atomic<bool> stop{false};
  std::atomic<int> written{0};
  std::thread writer([&] {
    for (uint32_t step = 0; !stop; ++step) {
      if (store_->episodes()
              .PutObservation(SampleObservation("ep-" + std::to_string(step % 4), step))
              .ok()) {
        ++written;
      }
    }
  });
  while (written < 50) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const std::string path = backend_->dir().file("backup.db");
  auto r = store_->Backup(path);
  const int after = written.load();
  stop = true;
  writer.join();
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->integrity, "ok");
  EXPECT_EQ(r->episodes, 4u);
  EXPECT_GE(r->observations, 50u);
  EXPECT_LE(r->observations, static_cast<uint64_t>(after));
  EXPECT_EQ(r->bytes, std::filesystem::file_size(path));
  EXPECT_FALSE(std::filesystem::exists(path + "-wal"));
  EXPECT_FALSE(std::filesystem::exists(path + ".partial"));

  StoreOptions o;
  o.path = path;
  auto copy = Store::Open(o);
  ASSERT_TRUE(copy.ok()) << copy.status().ToString();
  auto stats = (*copy)->Stats();
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->episodes, 4u);
  EXPECT_EQ(stats->observations, r->observations);
  uint64_t rows = 0;
  for (int e = 0; e < 4; ++e) {
    auto ep = (*copy)->episodes().GetEpisode("ep-" + std::to_string(e));
    ASSERT_TRUE(ep.ok());
    rows += ep->observation_count;
  }
  EXPECT_EQ(rows, r->observations);
}

TEST_F(SqliteStoreTest, ABackupRefusesPathsItMustNotWrite) {
  EXPECT_EQ(store_->Backup("relative.db").status().code(), Code::kInvalidArgument);
  EXPECT_EQ(store_->Backup(backend_->dir().file("backup.sqlite")).status().code(),
            Code::kInvalidArgument);
  EXPECT_EQ(store_->Backup(backend_->dir().file("himm.db")).status().code(),
            Code::kInvalidArgument);
  EXPECT_EQ(store_->Backup(backend_->dir().file("no-such-dir/backup.db")).status().code(),
            Code::kNotFound);
  ASSERT_TRUE(store_->Backup(backend_->dir().file("backup.db")).ok());
  const auto again = store_->Backup(backend_->dir().file("backup.db"));
  EXPECT_EQ(again.status().code(), Code::kAlreadyExists);
  EXPECT_NE(again.status().message().find("never replaces"), std::string::npos);
}

}  // namespace
}  // namespace store_test
}  // namespace himm::server
