// himmd as its own process, driven through libhimm_client over DDS on loopback.

#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>
#include <set>
#include <thread>

#include "../unit/test_util.h"
#include "harness.h"
#include "himm/common/episode_format.h"
#include "postgres_server.h"

namespace himm::testing {
namespace server_test {
namespace {

using client::Client;

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override { dds_ = IsolatedDds(); }

  std::unique_ptr<Himmd> StartServer(std::vector<std::string> extra = {}) {
    auto s = std::make_unique<Himmd>(tmp_.file("himm.db"), dds_, std::move(extra));
    s->Start();
    return s;
  }

  void TearDown() override {
    if (HasFailure()) {
      for (const auto& entry : std::filesystem::directory_iterator(tmp_.path())) {
        if (entry.path().extension() == ".log") {
          std::ifstream in(entry.path());
          std::cerr << "---- " << entry.path() << "\n" << in.rdbuf() << "\n";
        }
      }
    }
  }

  TempDir tmp_;
  wire::DdsOptions dds_;
};

TEST_F(ServerTest, IngestListShowAndStillThereAfterRestart) {
  auto server = StartServer();
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  auto begun = c->BeginEpisode(SampleEpisode("ep-restart"));
  ASSERT_TRUE(begun.ok()) << begun.status().ToString();
  EXPECT_EQ(begun->episode_id, "ep-restart");
  for (uint32_t s = 0; s < 5; ++s) {
    auto r = c->Ingest(SampleObservation("ep-restart", s));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_FALSE(r->duplicate);
  }
  ASSERT_TRUE(c->EndEpisode("ep-restart", {Success::kYes, true, "kitchen", 4.2}).ok());
  auto page = c->ListEpisodes({});
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->episodes.size(), 1u);
  EXPECT_EQ(page->episodes[0].observation_count, 5u);

  EXPECT_EQ(server->Stop(SIGTERM), 0) << server->Log();
  server = StartServer();
  // The same client rediscovers the restarted server.
  ASSERT_TRUE(c->WaitForServer(10000).ok());
  auto e = c->GetEpisode("ep-restart", {10000});
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->observation_count, 5u);
  EXPECT_TRUE(e->ended());
  EXPECT_EQ(e->outcome.answer, "kitchen");
  EXPECT_EQ(e->ground_truth_trajectory.size(), 3u);
  auto o = c->GetObservation("ep-restart", 4, true);
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  const Observation want = SampleObservation("ep-restart", 4);
  EXPECT_EQ(o->observation.rgb.data, want.rgb.data);
  EXPECT_EQ(o->observation.depth.data, want.depth.data);
  EXPECT_EQ(o->observation.pose.position, want.pose.position);
  auto again = c->Ingest(want);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->duplicate);
  EXPECT_EQ(c->stats().foreign_replies, 0u);
}

struct BadCase {
  const char* name;
  std::function<void(Observation&)> spoil;
  Code code;
  const char* fragment;
};

TEST_F(ServerTest, EveryBadInputGetsItsErrorAndTheServerKeepsServing) {
  auto server = StartServer({"--set", "limits.max_observation_bytes=300000", "--set",
                             "embedding_spaces=[{name: clip, dimension: 8}]"});
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->BeginEpisode(SampleEpisode("ep-bad")).ok());
  const std::vector<BadCase> cases = {
      {"nan pose", [](Observation& o) { o.pose.position.x() = std::nan(""); },
       Code::kInvalidArgument, "pose.position.x is NaN"},
      {"infinite pose", [](Observation& o) { o.pose.position.z() = INFINITY; },
       Code::kInvalidArgument, "pose.position.z is infinite"},
      {"non-unit quaternion", [](Observation& o) { o.pose.orientation.coeffs() *= 2; },
       Code::kInvalidArgument, "not a unit quaternion"},
      {"intrinsics vs image",
       [](Observation& o) {
         o.intrinsics.height = 480;
         o.intrinsics.cy = 240;
       },
       Code::kInvalidArgument, "but intrinsics say 64x480"},
      {"undecodable rgb", [](Observation& o) { o.rgb.data.resize(60); }, Code::kInvalidArgument,
       "rgb image cannot be decoded"},
      {"undecodable depth", [](Observation& o) { o.depth.data.assign(100, 7); },
       Code::kInvalidArgument, "depth bytes are not a PNG"},
      {"embedding size",
       [](Observation& o) {
         o.global_embedding = {"clip", {1, 2, 3}};
       },
       Code::kInvalidArgument, "has 3 values but space 'clip' is 8-dimensional"},
      {"unknown space",
       [](Observation& o) {
         o.global_embedding = {"dino", {1}};
       },
       Code::kInvalidArgument, "'dino' is not a declared embedding space"},
      {"unknown episode", [](Observation& o) { o.episode_id = "ep-nobody"; }, Code::kNotFound,
       "unknown episode 'ep-nobody'"},
      {"oversized",
       [](Observation& o) {
         o.decision_log.assign(1, 'x');
         o.rgb.data.resize(400000, 0);
       },
       Code::kResourceExhausted, "over the configured limit of 300000"},
      {"bad encoding", [](Observation& o) { o.rgb.encoding = ImageEncoding::kPng16Mm; },
       Code::kInvalidArgument, "rgb encoding must be jpeg or png"},
  };
  for (const auto& bc : cases) {
    Observation o = SampleObservation("ep-bad", 1);
    bc.spoil(o);
    auto r = c->Ingest(o);
    ASSERT_FALSE(r.ok()) << bc.name;
    EXPECT_EQ(r.status().code(), bc.code) << bc.name << ": " << r.status().ToString();
    EXPECT_NE(r.status().message().find(bc.fragment), std::string::npos)
        << bc.name << ": " << r.status().message();
  }
  // Duplicates: the same content is acknowledged, other content under the same key is not.
  const Observation good = SampleObservation("ep-bad", 1);
  ASSERT_TRUE(c->Ingest(good).ok());
  EXPECT_TRUE(c->Ingest(good)->duplicate);
  Observation conflicting = good;
  conflicting.decision_log = "changed my mind";
  EXPECT_EQ(c->Ingest(conflicting).status().code(), Code::kAlreadyExists);
  // Episode-level errors.
  Episode bad_episode = SampleEpisode("ep bad id");
  EXPECT_EQ(c->BeginEpisode(bad_episode).status().code(), Code::kInvalidArgument);
  EXPECT_EQ(c->GetEpisode("ep-nobody").status().code(), Code::kNotFound);
  EXPECT_EQ(c->GetObservation("ep-bad", 99, false).status().code(), Code::kNotFound);
  EpisodeFilter garbage;
  garbage.page_token = "nonsense";
  EXPECT_EQ(c->ListEpisodes(garbage).status().code(), Code::kInvalidArgument);
  ASSERT_TRUE(c->EndEpisode("ep-bad", {Success::kNo, false, "", 0}).ok());
  auto after_end = c->Ingest(SampleObservation("ep-bad", 2));
  EXPECT_EQ(after_end.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(after_end.status().message().find("has ended"), std::string::npos);
  EXPECT_EQ(c->EndEpisode("ep-bad", {Success::kYes, true, "other", 1}).status().code(),
            Code::kFailedPrecondition);

  // Still serving, nothing acknowledged was lost, nothing rejected was stored.
  auto info = c->ServerStatus(true);
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->observations, 1u);
  EXPECT_EQ(info->integrity, "ok");
  EXPECT_TRUE(server->running());
}

// himmd on each store backend: SQLite beside it, or a PostgreSQL server the test starts.
class ServerOnBackendTest : public ServerTest, public ::testing::WithParamInterface<std::string> {
 protected:
  void SetUp() override {
    ServerTest::SetUp();
    if (GetParam() != "postgresql") return;
    auto pg = PostgresServer::Start();
    ASSERT_TRUE(pg.ok()) << pg.status().ToString();
    postgres_ = std::move(pg).value();
  }

  std::unique_ptr<Himmd> StartOnBackend() {
    if (!postgres_) return StartServer();
    return StartServer({"--set", "store.backend=postgresql", "--set",
                        "store.postgresql=" + postgres_->conninfo()});
  }

  std::unique_ptr<PostgresServer> postgres_;
};

INSTANTIATE_TEST_SUITE_P(Backends, ServerOnBackendTest, ::testing::Values("sqlite", "postgresql"),
                         [](const auto& info) { return info.param; });

TEST_P(ServerOnBackendTest, KillNineLosesNoAcknowledgedStep) {
  auto server = StartOnBackend();
  client::ClientOptions opts;
  opts.ingest_window = 8;
  opts.max_attempts = 1;
  auto c = ConnectClient(dds_, opts);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->BeginEpisode(SampleEpisode("ep-crash")).ok());
  std::mutex mu;
  std::set<uint32_t> acked;
  std::atomic<bool> stop{false};
  std::thread producer([&] {
    std::vector<std::pair<uint32_t, std::future<Result<IngestResult>>>> inflight;
    for (uint32_t s = 0; s < 5000 && !stop; ++s) {
      inflight.emplace_back(s, c->IngestAsync(SampleObservation("ep-crash", s, 160, 120), {3000}));
      if (inflight.size() >= 8) {
        auto [step, f] = std::move(inflight.front());
        inflight.erase(inflight.begin());
        if (f.get().ok()) {
          std::lock_guard lock(mu);
          acked.insert(step);
        }
      }
    }
    for (auto& [step, f] : inflight) {
      if (f.get().ok()) {
        std::lock_guard lock(mu);
        acked.insert(step);
      }
    }
  });
  // Let a good number of steps land, then kill the server mid-stream.
  for (int i = 0; i < 200; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
    std::lock_guard lock(mu);
    if (acked.size() >= 150) break;
  }
  EXPECT_EQ(server->Stop(SIGKILL), 128 + SIGKILL);
  stop = true;
  producer.join();
  ASSERT_GE(acked.size(), 50u) << "too few steps acknowledged before the kill";

  server = StartOnBackend();
  auto c2 = ConnectClient(dds_);
  ASSERT_TRUE(c2);
  for (uint32_t step : acked) {
    auto o = c2->GetObservation("ep-crash", step, false, false, {10000});
    ASSERT_TRUE(o.ok()) << "acknowledged step " << step << " lost: " << o.status().ToString();
  }
  auto info = c2->ServerStatus(true, {30000});
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->integrity, "ok");
  EXPECT_GE(info->observations, acked.size());
  auto e = c2->GetEpisode("ep-crash");
  EXPECT_EQ(e->observation_count, info->observations);
}

TEST_F(ServerTest, TwoClientsAtOnceEachGetOnlyTheirOwnReplies) {
  auto server = StartServer();
  MakeEpisode(tmp_.file("recorded"), {"--steps", "40", "--episode-id", "ep-ctl"});
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->BeginEpisode(SampleEpisode("ep-lib")).ok());
  // A second client, in its own process, ingests at the same time.
  ProcessResult ctl;
  std::thread other([&] {
    ctl = Himmctl(dds_, {"--json", "ingest", tmp_.file("recorded"), "--no-progress"});
  });
  int calls = 1;
  for (uint32_t s = 0; s < 40; ++s) {
    ASSERT_TRUE(c->Ingest(SampleObservation("ep-lib", s)).ok());
    auto e = c->GetEpisode("ep-lib");
    ASSERT_TRUE(e.ok());
    EXPECT_EQ(e->episode_id, "ep-lib");
    EXPECT_EQ(e->observation_count, s + 1);
    calls += 2;
  }
  other.join();
  EXPECT_EQ(ctl.exit_code, 0) << ctl.err;
  EXPECT_NE(ctl.out.find("\"stored\": 40"), std::string::npos) << ctl.out;
  const auto stats = c->stats();
  EXPECT_EQ(stats.replies, static_cast<uint64_t>(calls));
  EXPECT_EQ(stats.foreign_replies, 0u) << "replies for the other client reached this one";
}

// `n` VGA observations of `episode` (noise JPEGs, slow to decode).
std::vector<Observation> SampleBatch(const std::string& episode, uint32_t n) {
  std::vector<Observation> out;
  for (uint32_t s = 0; s < n; ++s) out.push_back(SampleObservation(episode, s, 640, 480));
  return out;
}

TEST_F(ServerTest, OverloadedServerAnswersBusy) {
  auto server = StartServer({"--set", "workers.threads=1", "--set", "workers.queue_capacity=2"});
  client::ClientOptions opts;
  opts.max_attempts = 1;
  opts.retry_unavailable = false;
  opts.ingest_window = 64;
  auto c = ConnectClient(dds_, opts);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->BeginEpisode(SampleEpisode("ep-busy")).ok());
  // Made up front, so that requests arrive faster than one worker can decode them.
  const auto batch = SampleBatch("ep-busy", 64);
  std::vector<std::future<Result<IngestResult>>> futures;
  for (const auto& o : batch) futures.push_back(c->IngestAsync(o, {20000}));
  // A status is answered where it arrives, not queued behind the ingest: it is never busy.
  auto during = c->ServerStatus();
  EXPECT_TRUE(during.ok()) << "ServerStatus under overload: " << during.status().ToString();
  int ok = 0, busy = 0;
  for (auto& f : futures) {
    auto r = f.get();
    if (r.ok()) {
      ++ok;
    } else {
      EXPECT_EQ(r.status().code(), Code::kUnavailable) << r.status().ToString();
      EXPECT_NE(r.status().message().find("busy"), std::string::npos);
      ++busy;
    }
  }
  EXPECT_GT(busy, 0) << "a 1-thread server with a queue of 2 never pushed back";
  EXPECT_GT(ok, 0);
  auto info = c->ServerStatus();
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->observations, static_cast<uint64_t>(ok));
}

TEST_F(ServerTest, RetriesGetThroughABusyServer) {
  auto server = StartServer({"--set", "workers.threads=1", "--set", "workers.queue_capacity=2"});
  client::ClientOptions opts;
  opts.max_attempts = 20;
  opts.retry_backoff_ms = 5;
  opts.ingest_window = 32;
  auto c = ConnectClient(dds_, opts);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->BeginEpisode(SampleEpisode("ep-retry")).ok());
  const auto batch = SampleBatch("ep-retry", 32);
  std::vector<std::future<Result<IngestResult>>> futures;
  for (const auto& o : batch) futures.push_back(c->IngestAsync(o, {60000}));
  for (auto& f : futures) {
    auto r = f.get();
    EXPECT_TRUE(r.ok()) << r.status().ToString();
  }
  EXPECT_GT(c->stats().retries, 0u);
  EXPECT_EQ(c->GetEpisode("ep-retry")->observation_count, 32u);
}

// Three VGA observations (each above 64 KB, so fragmented) ingested and read back byte for
// byte; the seconds the ingest calls took.
double LargeImagesRoundTrip(const std::string& dir, const wire::DdsOptions& dds,
                            size_t* image_bytes) {
  MakeEpisode(dir, {"--steps", "3", "--width", "640", "--height", "480", "--rgb-noise", "6",
                    "--episode-id", "ep-vga"});
  auto reader = EpisodeReader::Open(dir);
  EXPECT_TRUE(reader.ok());
  if (!reader.ok()) return 0;
  auto c = ConnectClient(dds);
  EXPECT_TRUE(c);
  if (!c) return 0;
  Episode episode = (*reader)->episode();
  episode.end_ns = 0;  // begun open, like himmctl ingest does
  EXPECT_TRUE(c->BeginEpisode(episode).ok());
  double ingest_s = 0;
  *image_bytes = 0;
  for (size_t i = 0; i < (*reader)->step_count(); ++i) {
    auto o = (*reader)->LoadStep(i);
    EXPECT_TRUE(o.ok());
    if (!o.ok()) return 0;
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_TRUE(c->Ingest(*o).ok());
    ingest_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    auto back = c->GetObservation("ep-vga", o->step, true);
    EXPECT_TRUE(back.ok()) << back.status().ToString();
    if (!back.ok()) return 0;
    EXPECT_EQ(back->observation.rgb.data, o->rgb.data);
    EXPECT_EQ(back->observation.depth.data, o->depth.data);
    EXPECT_GT(o->depth.data.size() + o->rgb.data.size(), 64u * 1024) << "not a large sample";
    *image_bytes += o->depth.data.size() + o->rgb.data.size();
  }
  return ingest_s;
}

TEST_F(ServerTest, LargeImagesRoundTrip) {
  auto server = StartServer();
  size_t bytes = 0;
  LargeImagesRoundTrip(tmp_.file("vga"), dds_, &bytes);
}

// The lossy-link tuning on both ends (docs/operations.md): 1400-byte datagrams and writers
// paced by a flow controller. Samples still arrive whole, and no faster than the pace:
// the robot's ingest requests carry the images at 500 KB/s at most.
TEST_F(ServerTest, LargeImagesRoundTripInSmallDatagramsThroughPacedWriters) {
  dds_.udp_max_message_bytes = 1400;
  dds_.max_bytes_per_second = 500'000;
  auto server = StartServer();
  size_t bytes = 0;
  const double seconds = LargeImagesRoundTrip(tmp_.file("vga"), dds_, &bytes);
  EXPECT_GE(seconds, 0.9 * static_cast<double>(bytes) / 500'000) << bytes << " bytes";
}

// Replies are filtered on the writer side by client id; Fast DDS 2.9 leaves no room in a
// fragment for the filter information of several matched clients, and replies that go out
// in fragments were never sent while two or more clients were connected (docs/robustness.md).
// Two idle clients beside the one that asks, with full-size and with 1400-byte datagrams.
TEST_F(ServerTest, LargeRepliesReachTheirClientWhileOthersAreConnected) {
  for (const uint32_t datagram : {65500u, 1400u}) {
    SCOPED_TRACE(datagram);
    dds_.udp_max_message_bytes = datagram;
    Himmd server(tmp_.file("himm-" + std::to_string(datagram) + ".db"), dds_);
    server.Start();
    auto idle_a = ConnectClient(dds_);
    auto idle_b = ConnectClient(dds_);
    ASSERT_TRUE(idle_a && idle_b);
    size_t bytes = 0;
    LargeImagesRoundTrip(tmp_.file("vga-" + std::to_string(datagram)), dds_, &bytes);
    EXPECT_EQ(idle_a->stats().foreign_replies, 0u);
  }
}

TEST_F(ServerTest, ShutdownDrainsCheckpointsAndExitsZero) {
  auto server = StartServer();
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->BeginEpisode(SampleEpisode("ep-drain")).ok());
  std::vector<std::future<Result<IngestResult>>> futures;
  for (uint32_t s = 0; s < 16; ++s)
    futures.push_back(c->IngestAsync(SampleObservation("ep-drain", s)));
  futures.front().wait();
  EXPECT_EQ(server->Stop(SIGINT), 0) << server->Log();
  int ok = 0;
  for (auto& f : futures) {
    auto r = f.get();
    if (r.ok()) ++ok;
  }
  std::error_code ec;
  const auto wal = std::filesystem::file_size(tmp_.file("himm.db-wal"), ec);
  EXPECT_TRUE(ec || wal == 0) << "WAL left with " << wal << " bytes";
  EXPECT_NE(server->Log().find("event=stopped"), std::string::npos);
  server = StartServer();
  auto c2 = ConnectClient(dds_);
  ASSERT_TRUE(c2);
  EXPECT_GE(c2->GetEpisode("ep-drain")->observation_count, static_cast<uint32_t>(ok));
}

TEST_F(ServerTest, ASecondServerOnTheSameDatabaseRefusesToStart) {
  auto first = StartServer();
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  Himmd second(tmp_.file("himm.db"), IsolatedDds());
  second.Start();
  EXPECT_EQ(second.Wait(), 1);
  EXPECT_NE(second.Log().find("in use by another himmd"), std::string::npos) << second.Log();
  EXPECT_TRUE(c->ServerStatus().ok());
}

// One answerer per domain and partition: a second himmd beside a serving one refuses to start
// and names it (host, pid, database); another partition is another fleet.
TEST_F(ServerTest, ASecondServerOnTheSameDomainAndPartitionRefusesNamingTheFirst) {
  auto first = StartServer();
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  // (Discovery of the first can take a while on a loaded machine: the second looks longer.)
  Himmd second(tmp_.file("other.db"), dds_, {"--set", "dds.server_discovery_ms=5000"});
  second.Start();
  const std::optional<int> refused = second.WaitFor(60000);
  ASSERT_TRUE(refused.has_value()) << "the second himmd serves: " << second.Log();
  EXPECT_EQ(*refused, 1) << second.Log();
  const std::string log = second.Log();
  EXPECT_NE(log.find("another himmd answers on DDS domain " + std::to_string(dds_.domain)),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("pid " + std::to_string(first->pid())), std::string::npos) << log;
  EXPECT_NE(log.find("database " + tmp_.file("himm.db")), std::string::npos) << log;
  EXPECT_TRUE(c->ServerStatus().ok()) << "the first serves on";

  wire::DdsOptions elsewhere = dds_;
  elsewhere.partition += "-other";
  Himmd apart(tmp_.file("apart.db"), elsewhere);
  apart.Start();
  auto other = ConnectClient(elsewhere);
  ASSERT_TRUE(other);
  EXPECT_TRUE(other->ServerStatus().ok());
  EXPECT_EQ(apart.Stop(SIGTERM), 0) << apart.Log();
}

// Two himmd on purpose (dds.allow_other_servers): both serve, each logs the other, and a
// client that gets answers from both says so.
TEST_F(ServerTest, TwoServersAllowedOnOneDomainAreBothNamedToTheirClients) {
  auto first = StartServer({"--set", "dds.allow_other_servers=true"});
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  Himmd second(tmp_.file("other.db"), dds_, {"--set", "dds.allow_other_servers=true"});
  second.Start();
  // Up to 30 s: discovery of the second one is slow on a loaded machine under ASan.
  for (int i = 0; i < 600 && c->ServersSeen().size() < 2; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const std::vector<client::ServerIdentity> seen = c->ServersSeen();
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].pid, first->pid());
  EXPECT_EQ(seen[1].pid, second.pid());
  EXPECT_EQ(seen[1].database, tmp_.file("other.db"));
  // Both answer each call: the client counts the second answers.
  for (int i = 0; i < 100 && c->stats().replies_from_other_servers == 0; ++i) {
    ASSERT_TRUE(c->ServerStatus().ok());
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_GT(c->stats().replies_from_other_servers, 0u);
  // A new process learns of the second server as discovery goes: himmctl status waits for it.
  ProcessResult status;
  for (int attempt = 0; attempt < 6; ++attempt) {
    status = Himmctl(dds_, {"status"});
    if (status.err.find("warning") != std::string::npos) break;
  }
  EXPECT_EQ(status.exit_code, 0) << status.err;
  EXPECT_NE(status.err.find("warning: 2 himmd answer on DDS domain"), std::string::npos)
      << status.err;
  EXPECT_NE(status.err.find("pid " + std::to_string(second.pid())), std::string::npos)
      << status.err;
  EXPECT_NE(first->Log().find("event=other_server"), std::string::npos) << first->Log();
  EXPECT_EQ(second.Stop(SIGTERM), 0);
}

// A himmd killed and started again on its database is the same server, not a second one:
// clients that still hold the old one's announcement do not warn, and the new one starts.
TEST_F(ServerTest, ARestartedServerIsNotTakenForASecondOne) {
  auto server = StartServer();
  auto c = ConnectClient(dds_);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->ServerStatus().ok());
  const pid_t old_pid = server->pid();
  ASSERT_EQ(server->Stop(SIGKILL), 128 + SIGKILL);
  server->Start();
  for (int i = 0; i < 200; ++i) {
    const auto seen = c->ServersSeen();
    if (!seen.empty() && seen.front().pid == server->pid()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const auto seen = c->ServersSeen();
  ASSERT_EQ(seen.size(), 1u) << "the killed server " << old_pid << " is still listed";
  EXPECT_EQ(seen.front().pid, server->pid());
  const ProcessResult status = Himmctl(dds_, {"status"});
  EXPECT_EQ(status.exit_code, 0) << status.err;
  EXPECT_EQ(status.err.find("warning"), std::string::npos) << status.err;
}

TEST_F(ServerTest, NoServerIsReportedAsUnavailable) {
  client::ClientOptions opts;
  opts.dds = dds_;
  auto c = Client::Connect(opts);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ((*c)->WaitForServer(300).code(), Code::kUnavailable);
  auto r = (*c)->ServerStatus(false, {300});
  EXPECT_EQ(r.status().code(), Code::kUnavailable);
  EXPECT_NE(r.status().message().find("is the server running"), std::string::npos);
}

// True once every thread of `pid` is stopped (state T in /proc), false after 10 s.
bool WaitStopped(pid_t pid) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  const std::filesystem::path tasks = "/proc/" + std::to_string(pid) + "/task";
  while (std::chrono::steady_clock::now() < until) {
    bool all = true;
    std::error_code ec;
    for (const auto& task : std::filesystem::directory_iterator(tasks, ec)) {
      // "pid (comm) S ...": the state follows the last ')'.
      const std::string stat = ReadTextFile((task.path() / "stat").string());
      const size_t paren = stat.rfind(')');
      if (paren == std::string::npos || paren + 2 >= stat.size() || stat[paren + 2] != 'T') {
        all = false;
        break;
      }
    }
    if (all && !ec) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

// A call's deadline is measured on the client's clock: with himmd frozen (SIGSTOP), a call
// given a minute fails DEADLINE_EXCEEDED as soon as the injected clock passes the minute,
// after a few real milliseconds, not a real minute.
TEST_F(ServerTest, DeadlinesRunOnTheInjectedClock) {
  auto server = StartServer();
  FakeClock clock;
  client::ClientOptions opts;
  opts.dds = dds_;
  opts.clock = &clock;
  auto c = Client::Connect(opts);
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE((*c)->WaitForServer(15000).ok());
  ASSERT_TRUE((*c)->ServerStatus(false, {10000}).ok());
  ASSERT_EQ(kill(server->pid(), SIGSTOP), 0);
  // SIGSTOP stops the process only once one of its threads takes the signal: on a loaded
  // machine another thread can still answer in the meantime.
  ASSERT_TRUE(WaitStopped(server->pid())) << "himmd did not stop within 10 s";
  auto call = std::async(std::launch::async, [&] { return (*c)->ServerStatus(false, {60000}); });
  EXPECT_EQ(call.wait_for(std::chrono::milliseconds(500)), std::future_status::timeout)
      << "answered although himmd is stopped and the clock has not moved";
  const auto real_start = std::chrono::steady_clock::now();
  clock.Advance(61'000'000'000);
  ASSERT_EQ(call.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  const auto real_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                           std::chrono::steady_clock::now() - real_start)
                           .count();
  auto r = call.get();
  EXPECT_EQ(r.status().code(), Code::kDeadlineExceeded) << r.status().ToString();
  EXPECT_LT(real_ms, 2000) << "the deadline waited on the real clock";
  ASSERT_EQ(kill(server->pid(), SIGCONT), 0);
  EXPECT_TRUE((*c)->ServerStatus(false, {10000}).ok()) << "himmd serves again once resumed";
}

// The shipped configuration leaves to the ROS 2 environment what it decides: each variable
// holds with deploy/himmd.example.yaml, --print-config says where every value came from, a
// file or a flag still wins where it writes the key, and a variable himmd cannot read is an
// error rather than the default.
class HimmdEnvironmentTest : public ::testing::Test {
 protected:
  void TearDown() override {
    for (const char* v : {"ROS_DOMAIN_ID", "ROS_DISCOVERY_SERVER", "ROS_SECURITY_ENABLE",
                          "ROS_SECURITY_KEYSTORE", "ROS_SECURITY_ENCLAVE", "ROS_SECURITY_STRATEGY"})
      ::unsetenv(v);
  }
  // himmd --config <the shipped file> --print-config, with `env` set.
  static ProcessResult PrintConfig(const std::vector<std::pair<const char*, const char*>>& env,
                                   std::vector<std::string> extra = {}) {
    for (const auto& [name, value] : env) ::setenv(name, value, 1);
    std::vector<std::string> args = {"--config", kShipped, "--print-config"};
    args.insert(args.end(), extra.begin(), extra.end());
    ProcessResult r = himm::Run(HIMMD_BIN, args);
    for (const auto& [name, value] : env) ::unsetenv(name);
    return r;
  }
  static constexpr const char* kShipped = HIMM_SOURCE_DIR "/deploy/himmd.example.yaml";
};

TEST_F(HimmdEnvironmentTest, EachRosVariableHoldsWithTheShippedFile) {
  struct Case {
    const char* variable;
    const char* value;
    std::string line;  // as --print-config shows it
  };
  const std::vector<Case> cases = {
      {"ROS_DOMAIN_ID", "77", "domain: 77  # environment ROS_DOMAIN_ID"},
      {"ROS_DISCOVERY_SERVER", "10.0.0.5:11811;10.0.0.6:11811",
       "discovery_servers: [10.0.0.5:11811, 10.0.0.6:11811]  # environment ROS_DISCOVERY_SERVER"},
      {"ROS_SECURITY_ENABLE", "true", "enable: true  # environment ROS_SECURITY_ENABLE"},
      {"ROS_SECURITY_KEYSTORE", "/srv/keys",
       "keystore: /srv/keys  # environment ROS_SECURITY_KEYSTORE"},
      {"ROS_SECURITY_ENCLAVE", "/himm/server",
       "enclave: /himm/server  # environment ROS_SECURITY_ENCLAVE"},
      {"ROS_SECURITY_STRATEGY", "Permissive",
       "strategy: Permissive  # environment ROS_SECURITY_STRATEGY"}};
  for (const Case& c : cases) {
    const ProcessResult r = PrintConfig({{c.variable, c.value}});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find(c.line), std::string::npos) << c.variable << "\n" << r.out;
  }
  const ProcessResult plain = PrintConfig({});
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_NE(plain.out.find("domain: 0  # default"), std::string::npos) << plain.out;
  EXPECT_NE(plain.out.find("enable: false  # default"), std::string::npos) << plain.out;
  EXPECT_NE(plain.out.find(std::string("threads: 4  # file ") + kShipped), std::string::npos)
      << plain.out;
}

TEST_F(HimmdEnvironmentTest, FilesAndFlagsWinWhereTheyWriteAndBadVariablesAreRefused) {
  TempDir tmp;
  const std::string pinned = tmp.file("pinned.yaml");
  std::ofstream(pinned) << "dds:\n  domain: 12\n";
  ::setenv("ROS_DOMAIN_ID", "77", 1);
  const ProcessResult file = himm::Run(HIMMD_BIN, {"--config", pinned, "--print-config"});
  ASSERT_EQ(file.exit_code, 0) << file.err;
  EXPECT_NE(file.out.find("domain: 12  # file " + pinned), std::string::npos) << file.out;
  const ProcessResult flag = himm::Run(HIMMD_BIN, {"--config", pinned, "--domain", "5", "--set",
                                                   "workers.threads=2", "--print-config"});
  ASSERT_EQ(flag.exit_code, 0) << flag.err;
  EXPECT_NE(flag.out.find("domain: 5  # flag --domain"), std::string::npos) << flag.out;
  EXPECT_NE(flag.out.find("threads: 2  # flag --set workers.threads"), std::string::npos)
      << flag.out;

  for (const auto& [variable, value] :
       std::vector<std::pair<const char*, const char*>>{{"ROS_DOMAIN_ID", "seventy"},
                                                        {"ROS_DOMAIN_ID", "300"},
                                                        {"ROS_SECURITY_ENABLE", "yes"}}) {
    const ProcessResult bad = PrintConfig({{variable, value}});
    EXPECT_EQ(bad.exit_code, 2) << variable << "=" << value << "\n" << bad.out;
    EXPECT_NE(bad.err.find(variable), std::string::npos) << bad.err;
  }
}

// ROS_SECURITY_ENABLE=true with the shipped file turns security on: without a keystore
// himmd refuses to start and names what is missing, instead of serving in the open.
TEST_F(HimmdEnvironmentTest, SecurityFromTheEnvironmentIsOnWithTheShippedFile) {
  TempDir tmp;
  ::setenv("ROS_SECURITY_ENABLE", "true", 1);
  ::setenv("ROS_DOMAIN_ID", std::to_string(IsolatedDds().domain).c_str(), 1);
  const ProcessResult r =
      himm::Run(HIMMD_BIN, {"--config", kShipped, "--db", tmp.file("himm.db")}, 60000);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("ROS_SECURITY_KEYSTORE"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("event=serving"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace server_test
}  // namespace himm::testing
