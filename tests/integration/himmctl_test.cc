// himmctl as its own process against himmd as its own process.

#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>
#include <thread>

#include "../unit/test_util.h"
#include "harness.h"
#include "himm/common/episode_format.h"
#include "himm/common/image_codec.h"
#include "synthetic_room.h"

namespace himm::testing {
namespace himmctl_test {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

class HimmctlTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), dds_);
    server_->Start();
    MakeEpisode(tmp_.file("recorded"), {"--steps", "6", "--episode-id", "ep-ctl-1"});
  }

  ProcessResult Ctl(const std::vector<std::string>& args) { return Himmctl(dds_, args); }

  static json Parse(const ProcessResult& r) { return ParseJsonOutput(r); }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
};

TEST_F(HimmctlTest, IngestListShowExportRoundTrip) {
  auto ingest = Ctl({"--json", "ingest", tmp_.file("recorded")});
  ASSERT_EQ(ingest.exit_code, 0) << ingest.err;
  json j = Parse(ingest);
  EXPECT_EQ(j["stored"], 6);
  EXPECT_EQ(j["ended"], true);
  EXPECT_NE(ingest.err.find("100%"), std::string::npos) << "no progress shown";

  auto list = Ctl({"--json", "episodes", "list"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  json episodes = Parse(list);
  ASSERT_EQ(episodes.size(), 1u);
  EXPECT_EQ(episodes[0]["episode_id"], "ep-ctl-1");
  EXPECT_EQ(episodes[0]["observation_count"], 6);
  EXPECT_EQ(episodes[0]["outcome"]["answer"], "red");

  auto text = Ctl({"episodes", "list", "--env", "synthetic-room"});
  EXPECT_NE(text.out.find("ep-ctl-1"), std::string::npos);
  EXPECT_EQ(Ctl({"episodes", "list", "--env", "elsewhere"}).out, "no episodes\n");

  const std::string rgb = tmp_.file("out.jpg"), depth = tmp_.file("out.png");
  auto show =
      Ctl({"--json", "observations", "show", "ep-ctl-1", "2", "--rgb", rgb, "--depth", depth});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  json o = Parse(show);
  EXPECT_EQ(o["step"], 2);
  EXPECT_EQ(o["rgb"]["encoding"], "jpeg");
  EXPECT_EQ(*ReadFileBytes(rgb), *ReadFileBytes(tmp_.path() / "recorded/rgb/000002.jpg"));
  EXPECT_EQ(*ReadFileBytes(depth), *ReadFileBytes(tmp_.path() / "recorded/depth/000002.png"));

  auto exported = Ctl({"export", "ep-ctl-1", tmp_.file("exported"), "--no-progress"});
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  // Lossless: the same metadata and the same bytes of every file; what the server derived
  // (built-in embeddings of the image and of region labels) comes on top.
  json recorded = json::parse(*ReadFileBytes(tmp_.path() / "recorded/episode.json"));
  json exported_json = json::parse(*ReadFileBytes(tmp_.path() / "exported/episode.json"));
  ASSERT_EQ(exported_json["steps"].size(), recorded["steps"].size());
  for (auto& step : exported_json["steps"]) {
    ASSERT_EQ(step["global_embedding"]["space"], "himm-image-v1");
    EXPECT_EQ(step["global_embedding"]["values"].size(), 256u);
    step.erase("global_embedding");
    for (auto& region : step["regions"]) {
      ASSERT_EQ(region["embedding"]["space"], "himm-text-v1");
      region.erase("embedding");
    }
  }
  exported_json["embedding_spaces"] = json::array();
  EXPECT_EQ(recorded, exported_json);
  for (const auto& entry : fs::recursive_directory_iterator(tmp_.path() / "recorded")) {
    if (!entry.is_regular_file()) continue;
    const auto rel = fs::relative(entry.path(), tmp_.path() / "recorded");
    if (rel == "episode.json") continue;
    EXPECT_EQ(*ReadFileBytes(entry.path()), *ReadFileBytes(tmp_.path() / "exported" / rel)) << rel;
  }

  auto from_export = Ctl({"--json", "ingest", tmp_.file("exported"), "--no-progress"});
  ASSERT_EQ(from_export.exit_code, 0) << from_export.err;
  EXPECT_EQ(Parse(from_export)["duplicates"], 6) << "an export must ingest as duplicates";

  auto again = Ctl({"--json", "ingest", tmp_.file("recorded"), "--no-progress"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  json j2 = Parse(again);
  EXPECT_EQ(j2["stored"], 0);
  EXPECT_EQ(j2["duplicates"], 6);
  EXPECT_EQ(j2["episode_duplicate"], true);
}

// An online backup while a robot keeps ingesting: himmctl backup answers with a copy that
// passed its check, and a himmd started on the copy (restore by path) serves what it holds.
TEST_F(HimmctlTest, ABackupUnderWriteLoadIsWholeAndServesWhenRestoredByPath) {
  ASSERT_EQ(Ctl({"ingest", "--no-progress", tmp_.file("recorded")}).exit_code, 0);
  auto robot = ConnectClient(dds_);
  ASSERT_TRUE(robot);
  ASSERT_TRUE(robot->BeginEpisode(SampleEpisode("ep-load")).ok());
  std::atomic<bool> stop{false};
  std::atomic<int> acked{0};
  std::thread load([&] {
    for (uint32_t step = 0; !stop; ++step) {
      if (robot->Ingest(SampleObservation("ep-load", step)).ok()) ++acked;
    }
  });
  while (acked < 20) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const std::string copy = tmp_.file("backup.db");
  const ProcessResult backup = Ctl({"--json", "backup", copy});
  const int acked_after = acked.load();
  stop = true;
  load.join();
  ASSERT_EQ(backup.exit_code, 0) << backup.out << backup.err;
  const json b = Parse(backup);
  EXPECT_EQ(b["integrity"], "ok");
  EXPECT_EQ(b["episodes"], 2);
  EXPECT_GE(b["observations"].get<int>(), 6 + 20);
  EXPECT_LE(b["observations"].get<int>(), 6 + acked_after);
  EXPECT_NE(server_->Log().find("event=backup"), std::string::npos);

  // Refused, with the reason: a relative path, an existing file.
  const ProcessResult relative = Ctl({"backup", "backup.db"});
  EXPECT_EQ(relative.exit_code, 5) << relative.err;
  EXPECT_NE(relative.err.find("not absolute"), std::string::npos) << relative.err;
  const ProcessResult again = Ctl({"backup", copy});
  EXPECT_EQ(again.exit_code, 1) << again.err;
  EXPECT_NE(again.err.find("never replaces"), std::string::npos) << again.err;

  wire::DdsOptions restored_dds = dds_;
  restored_dds.partition += "-restored";
  Himmd restored(copy, restored_dds);
  restored.Start();
  const ProcessResult show =
      Himmctl(restored_dds, {"--timeout", "20000", "--json", "episodes", "show", "ep-ctl-1"});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_EQ(Parse(show)["observation_count"], 6);
  const ProcessResult status = Himmctl(restored_dds, {"--json", "status"});
  ASSERT_EQ(status.exit_code, 0) << status.err;
  EXPECT_EQ(Parse(status)["observations"], b["observations"]);
  EXPECT_EQ(restored.Stop(SIGTERM), 0) << restored.Log();
}

TEST_F(HimmctlTest, StatusAndDeleteAndRestart) {
  ASSERT_EQ(Ctl({"ingest", tmp_.file("recorded"), "--no-progress"}).exit_code, 0);
  auto status = Ctl({"--json", "status", "--check"});
  ASSERT_EQ(status.exit_code, 0) << status.err;
  json s = Parse(status);
  EXPECT_EQ(s["episodes"], 1);
  EXPECT_EQ(s["observations"], 6);
  EXPECT_EQ(s["integrity"], "ok");
  EXPECT_EQ(s["schema_version"], 10);
  std::set<std::string> queues;
  for (const auto& q : s["queues"]) queues.insert(q["name"].get<std::string>());
  EXPECT_EQ(queues,
            (std::set<std::string>{"requests", "store_writes", "map_updates", "index_pending"}));
  // Global options may follow the command, also inside a group.
  auto after = Ctl({"status", "--json", "--timeout", "10000"});
  ASSERT_EQ(after.exit_code, 0) << after.err;
  EXPECT_EQ(Parse(after)["observations"], 6);
  auto listed = Ctl({"episodes", "list", "--json"});
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  EXPECT_EQ(Parse(listed).size(), 1u);

  ASSERT_EQ(server_->Stop(SIGTERM), 0);
  server_->Start();
  auto shown = Ctl({"--json", "--timeout", "10000", "episodes", "show", "ep-ctl-1"});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_EQ(Parse(shown)["observation_count"], 6);

  auto deleted = Ctl({"--json", "episodes", "delete", "ep-ctl-1"});
  ASSERT_EQ(deleted.exit_code, 0) << deleted.err;
  EXPECT_EQ(Parse(deleted)["observations_deleted"], 6);
  EXPECT_EQ(Ctl({"episodes", "show", "ep-ctl-1"}).exit_code, 4);
}

TEST_F(HimmctlTest, ErrorsHaveMeaningfulExitCodesAndMessages) {
  auto missing = Ctl({"episodes", "show", "ep-nobody"});
  EXPECT_EQ(missing.exit_code, 4);
  EXPECT_NE(missing.err.find("NOT_FOUND: unknown episode 'ep-nobody'"), std::string::npos)
      << missing.err;
  auto missing_json = Ctl({"--json", "observations", "show", "ep-nobody", "0"});
  EXPECT_EQ(missing_json.exit_code, 4);
  EXPECT_EQ(Parse(missing_json)["error"]["code"], "NOT_FOUND");
  EXPECT_EQ(Ctl({"episodes", "frobnicate"}).exit_code, 2);
  EXPECT_EQ(Ctl({"ingest", tmp_.file("no-such-dir")}).exit_code, 2);
  // A misspelled command is named, with the nearest one.
  for (const auto& [line, said] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"statu"}, "unknown command 'statu' for himmctl; did you mean 'status'?"},
           {{"episodes", "lst"},
            "unknown command 'lst' for himmctl episodes; did you mean 'list'?"},
           {{"rules", "xtract", "--split", "train"},
            "unknown command 'xtract' for himmctl rules; did you mean 'extract'?"}}) {
    auto r = Ctl(line);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find(said), std::string::npos) << r.err;
  }
  // An output path that cannot be written: exit 1, the path and the system's reason.
  ASSERT_EQ(Ctl({"ingest", tmp_.file("recorded"), "--no-progress"}).exit_code, 0);
  auto unwritable = Ctl({"map", "render", "ep-ctl-1", "-o", tmp_.file("no-such-dir") + "/map.png"});
  EXPECT_EQ(unwritable.exit_code, 1) << unwritable.err;
  EXPECT_NE(unwritable.err.find("cannot write " + tmp_.file("no-such-dir") +
                                "/map.png: No such file or directory"),
            std::string::npos)
      << unwritable.err;
  auto help = Ctl({"--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Exit codes"), std::string::npos);

  wire::DdsOptions nobody = dds_;
  nobody.partition += "-empty";
  auto unreachable = Himmctl(nobody, {"--timeout", "400", "status"});
  EXPECT_EQ(unreachable.exit_code, 3);
  EXPECT_NE(unreachable.err.find("no himmd found"), std::string::npos) << unreachable.err;
}

// A careless recording: numbers out of range and paths that are not image files. Each is
// refused with exit code 5 (input invalid), naming the field, and the bad step is not stored
// watch --count N ends after N events whichever himmd published them: here two before a kill
// -9 of himmd and one from the himmd started again on its database.
TEST_F(HimmctlTest, WatchCountsEventsAcrossAServerRestart) {
  ChildProcess watch;
  std::vector<std::string> args = DdsArgs(dds_, true);
  args.insert(args.end(), {"watch", "--count", "3"});
  const std::string out = tmp_.file("watch.out"), err = tmp_.file("watch.err");
  ASSERT_TRUE(watch.Start(HIMMCTL_BIN, args, out, err));
  for (int i = 0; i < 200 && ReadTextFile(err).find("watching") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(Ctl({"ingest", tmp_.file("recorded"), "--no-progress"}).exit_code, 0);  // 2 events
  for (int i = 0; i < 200 && ReadTextFile(out).find("episode_ended") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(server_->Stop(SIGKILL), 128 + SIGKILL);
  server_->Start();
  ASSERT_EQ(Ctl({"episodes", "delete", "ep-ctl-1"}).exit_code, 0);  // the third
  const std::optional<int> code = watch.WaitFor(60000);
  ASSERT_TRUE(code.has_value()) << "watch --count 3 did not end: " << ReadTextFile(out);
  EXPECT_EQ(*code, 0) << ReadTextFile(err);
  const std::string events = ReadTextFile(out);
  EXPECT_EQ(std::count(events.begin(), events.end(), '\n'), 3) << events;
  EXPECT_NE(events.find("episode_deleted"), std::string::npos) << events;
}

// (they used to wrap around, or abort himmctl with rc 134).
TEST_F(HimmctlTest, BrokenRecordingsAreRefusedNotStoredNotFatal) {
  const fs::path shipped = fs::path(HIMM_SOURCE_DIR) / "tests/data/room-train-0001";
  const std::string text = ReadTextFile((shipped / "episode.json").string());
  auto broken = [&](const std::string& name, const std::function<void(std::string&)>& edit) {
    const fs::path dir = tmp_.path() / name;
    fs::copy(shipped, dir, fs::copy_options::recursive);
    std::string t = text;
    edit(t);
    std::ofstream(dir / "episode.json") << t;
    return dir.string();
  };
  auto replace = [](std::string& t, const std::string& from, const std::string& to) {
    const auto at = t.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {broken("negative-step", [&](std::string& t) { replace(t, "\"step\": 0", "\"step\": -1"); }),
       "steps[0].step = -1 is outside 0..4294967295"},
      {broken("wrapped-step",
              [&](std::string& t) { replace(t, "\"step\": 0", "\"step\": 4294967301"); }),
       "steps[0].step = 4294967301 is outside 0..4294967295"},
      {broken("huge-number", [&](std::string& t) { replace(t, "\"cx\": 80.0", "\"cx\": 1e999"); }),
       "episode.json"},
      {broken("directory-image",
              [&](std::string& t) { replace(t, "\"rgb/000000.jpg\"", "\"rgb\""); }),
       "is not a regular file"},
      // Problems past the first step: the whole recording is checked before anything is
      // stored, so nothing of these is either.
      {broken("bad-quaternion-at-step-3",
              [&](std::string& t) {
                const auto at = t.find("\"decision_log\": \"step 3:");
                ASSERT_NE(at, std::string::npos);
                const auto q = t.find("\"orientation\": [", at);
                ASSERT_NE(q, std::string::npos);
                t.replace(q, std::string("\"orientation\": [").size(), "\"orientation\": [3, ");
                const auto end = t.find(']', q);
                const auto last = t.rfind(',', end);
                t.erase(last, end - last);  // four numbers again, no longer a unit quaternion
              }),
       "(step 3)"},
      {[&] {
         const std::string dir = broken("missing-image-at-step-5", [](std::string&) {});
         fs::remove(fs::path(dir) / "rgb" / "000005.jpg");
         return dir;
       }(),
       "000005.jpg"}};
  for (const auto& [dir, why] : cases) {
    const auto r = Ctl({"ingest", dir});
    EXPECT_NE(r.exit_code, 0) << dir << ": " << r.err;
    EXPECT_NE(r.err.find(why), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("nothing was stored"), std::string::npos) << r.err;
  }
  // No episode was begun and no observation stored.
  auto status = Ctl({"--json", "status"});
  ASSERT_EQ(status.exit_code, 0) << status.err;
  EXPECT_EQ(Parse(status)["observations"], 0) << status.out;
  EXPECT_EQ(Parse(status)["episodes"], 0) << status.out;
}

// A server that goes away in the middle of an ingest: himmctl says how many steps were
// stored, that the episode is open, and the command that resumes it, which then finishes it.
TEST_F(HimmctlTest, AnIngestCutShortSaysWhatItLeftAndHowToResume) {
  const std::string dir = tmp_.file("long");
  MakeEpisode(dir, {"--steps", "400", "--episode-id", "ep-long"});
  ChildProcess ingest;
  std::vector<std::string> args = DdsArgs(dds_, true);
  // Paced to about 10 steps a second, so that the server can go away in the middle.
  for (const char* a :
       {"--max-bytes-per-second", "200000", "ingest", "--no-progress", "--window", "2"})
    args.emplace_back(a);
  args.push_back(dir);
  ASSERT_TRUE(ingest.Start(HIMMCTL_BIN, args, tmp_.file("ingest.out"), tmp_.file("ingest.err")));
  auto watcher = ConnectClient(dds_);
  ASSERT_TRUE(watcher);
  for (int i = 0; i < 600; ++i) {
    auto s = watcher->ServerStatus();
    if (s.ok() && s->observations >= 20) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_LT(watcher->ServerStatus()->observations, 400u) << "the ingest ended before the cut";
  ASSERT_EQ(server_->Stop(SIGKILL), 128 + SIGKILL);
  const int code = ingest.Wait();
  const std::string err = ReadTextFile(tmp_.file("ingest.err"));
  EXPECT_EQ(code, 3) << err;  // UNAVAILABLE: the server is gone
  EXPECT_NE(err.find("steps are stored and episode ep-long is open: run `himmctl ingest " + dir +
                     "` again to resume"),
            std::string::npos)
      << err;

  server_->Start();
  auto resumed = Ctl({"--json", "ingest", dir, "--no-progress"});
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_GT(Parse(resumed)["duplicates"].get<int>(), 0) << "the stored steps came back";
  auto shown = Ctl({"--json", "episodes", "show", "ep-long"});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_EQ(Parse(shown)["observation_count"], 400);
  EXPECT_EQ(Parse(shown)["ended"], true);
}

}  // namespace
}  // namespace himmctl_test
}  // namespace himm::testing

namespace himm::testing {
namespace himmctl_test {
namespace {

TEST(ShippedDataTest, EpisodesAreWhatTheGeneratorMakes) {
  TempDir tmp;
  const fs::path shipped = fs::path(HIMM_SOURCE_DIR) / "tests/data";
  MakeEpisode(tmp.file("room-train-0001"),
              {"--steps", "12", "--episode-id", "room-train-0001", "--answer", "white"});
  MakeEpisode(tmp.file("room-live-0002"),
              {"--steps", "6", "--episode-id", "room-live-0002", "--split", "live", "--rgb-format",
               "png", "--robot", "sim-robot-2", "--open", "--start", "1765686400"});
  size_t files = 0;
  for (const char* name : {"room-train-0001", "room-live-0002"}) {
    for (const auto& entry : fs::recursive_directory_iterator(shipped / name)) {
      if (!entry.is_regular_file()) continue;
      const auto rel = fs::relative(entry.path(), shipped);
      EXPECT_EQ(*ReadFileBytes(entry.path()), *ReadFileBytes(tmp.path() / rel))
          << rel << " differs from the generator's output; regenerate tests/data "
          << "(docs/episode-format.md)";
      ++files;
    }
  }
  EXPECT_GT(files, 30u);
}

TEST_F(HimmctlTest, ShippedEpisodesIngestAsTheQuickstartSays) {
  const fs::path shipped = fs::path(HIMM_SOURCE_DIR) / "tests/data";
  for (const char* name : {"room-train-0001", "room-live-0002"}) {
    auto r = Ctl({"ingest", (shipped / name).string(), "--no-progress"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  auto list = Ctl({"--json", "episodes", "list"});
  json episodes = Parse(list);
  ASSERT_EQ(episodes.size(), 2u);
  std::map<std::string, json> by_id;
  for (const auto& e : episodes) by_id[e["episode_id"]] = e;
  EXPECT_EQ(by_id["room-train-0001"]["ended"], true);
  EXPECT_EQ(by_id["room-train-0001"]["observation_count"], 12);
  EXPECT_EQ(by_id["room-live-0002"]["ended"], false);
  EXPECT_EQ(by_id["room-live-0002"]["split"], "live");
  auto train = Ctl({"--json", "episodes", "list", "--split", "train"});
  EXPECT_EQ(Parse(train).size(), 1u);
  auto rgb = tmp_.file("q.jpg");
  ASSERT_EQ(Ctl({"observations", "show", "room-train-0001", "0", "--rgb", rgb}).exit_code, 0);
  EXPECT_EQ(*ReadFileBytes(rgb), *ReadFileBytes(shipped / "room-train-0001/rgb/000000.jpg"));
}

}  // namespace
}  // namespace himmctl_test
}  // namespace himm::testing

namespace himm::testing {
namespace himmctl_test {
namespace {

TEST_F(HimmctlTest, MapIsBuiltOnIngestRenderedAndKeptAcrossRestarts) {
  ASSERT_EQ(Ctl({"ingest", tmp_.file("recorded"), "--no-progress"}).exit_code, 0);
  auto shown = Ctl({"--json", "map", "show", "ep-ctl-1"});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  json m = Parse(shown);
  EXPECT_EQ(m["observations"], 6);
  EXPECT_GT(m["free_m2"].get<double>(), 5.0);
  EXPECT_GT(m["occupied_m2"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(m["cell_size"].get<double>(), 0.1);

  const std::string png = tmp_.file("map.png");
  auto rendered = Ctl({"map", "render", "ep-ctl-1", "-o", png, "--frontiers", "--poses", "0",
                       "--poses", "3", "--scale", "3"});
  ASSERT_EQ(rendered.exit_code, 0) << rendered.err;
  const cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty()) << "not a PNG";
  // Cropped to what was seen (the room, 6 x 4 m) and 1 m around, 3 pixels a cell, with the
  // 190-pixel legend beside it: narrower than the whole grid.
  EXPECT_LT(img.cols, m["width"].get<int>() * 3 + 190);
  EXPECT_GE(img.cols, 80 * 3 + 190);
  EXPECT_GE(img.rows, 60 * 3);
  // Highlighted poses are drawn in red: some pixel is clearly red.
  bool red = false;
  for (int y = 0; y < img.rows && !red; ++y) {
    for (int x = 0; x < img.cols && !red; ++x) {
      const auto& p = img.at<cv::Vec3b>(y, x);
      red = p[2] > 180 && p[1] < 80 && p[0] < 80;
    }
  }
  EXPECT_TRUE(red) << "no highlighted pose on the map";

  ASSERT_EQ(server_->Stop(SIGTERM), 0);
  server_->Start();
  auto again = Ctl({"--json", "--timeout", "10000", "map", "show", "ep-ctl-1"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(Parse(again)["observations"], 6);
  EXPECT_EQ(Parse(again)["frontiers"], m["frontiers"]) << "frontier ids changed over a restart";
  EXPECT_EQ(Ctl({"map", "show", "ep-nobody"}).exit_code, 4);
}

// The synthetic room's object of this label.
const RoomObject& Object(const std::string& label) {
  for (const auto& o : RoomObjects()) {
    if (o.label == label) return o;
  }
  throw std::runtime_error("no " + label + " in the room");
}

TEST_F(HimmctlTest, QueryFindsWhereAnObjectOfTheRecordedRoomWasSeen) {
  const fs::path shipped = fs::path(HIMM_SOURCE_DIR) / "tests/data";
  ASSERT_EQ(Ctl({"ingest", (shipped / "room-train-0001").string(), "--no-progress"}).exit_code, 0);
  // Asked with another word than the detector's label ("refrigerator").
  auto r = Ctl({"--json", "query", "where is the fridge?", "--env", "synthetic-room", "-k", "3"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json q = Parse(r);
  EXPECT_EQ(q["decomposition"]["target_object"], "fridge");
  ASSERT_EQ(q["evidence"].size(), 3u);
  const RoomObject& fridge = Object("refrigerator");
  for (const auto& e : q["evidence"]) {
    EXPECT_EQ(e["tier"], "target");
    EXPECT_EQ(e["label"], "refrigerator");
    EXPECT_EQ(e["episode_id"], "room-train-0001");
    // The region's 3D box (computed by the server from depth and mask) is the fridge's.
    ASSERT_TRUE(e.contains("box_3d"));
    for (int i = 0; i < 3; ++i) {
      const double centre =
          (e["box_3d"]["min"][i].get<double>() + e["box_3d"]["max"][i].get<double>()) / 2;
      EXPECT_GT(centre, fridge.min[i] - 0.1) << "axis " << i;
      EXPECT_LT(centre, fridge.max[i] + 0.1) << "axis " << i;
    }
    // And the observation really shows it: its stored region says so.
    auto shown = Ctl({"--json", "observations", "show", "room-train-0001",
                      std::to_string(e["step"].get<int>())});
    ASSERT_EQ(shown.exit_code, 0) << shown.err;
    const json observation = Parse(shown);
    bool has = false;
    for (const auto& region : observation["regions"]) has |= region["label"] == "refrigerator";
    EXPECT_TRUE(has) << "step " << e["step"];
  }

  // Target first, then relative objects; each region once.
  auto both = Ctl({"--json", "query", "is the refrigerator to the right of the sofa?"});
  ASSERT_EQ(both.exit_code, 0) << both.err;
  const json b = Parse(both);
  ASSERT_FALSE(b["evidence"].empty());
  EXPECT_EQ(b["evidence"][0]["tier"], "target");
  std::set<int64_t> regions;
  bool seen_relative = false;
  for (const auto& e : b["evidence"]) {
    if (e["tier"] == "relative_object") {
      seen_relative = true;
      EXPECT_EQ(e["label"], "sofa");
    } else {
      EXPECT_FALSE(seen_relative) << "a target after a relative object";
    }
    EXPECT_TRUE(regions.insert(e["region_id"].get<int64_t>()).second);
  }
  EXPECT_TRUE(seen_relative);

  const std::string png = tmp_.file("evidence.png");
  auto drawn = Ctl({"query", "where is the sofa", "--render", png});
  ASSERT_EQ(drawn.exit_code, 0) << drawn.err;
  EXPECT_NE(drawn.out.find("sofa"), std::string::npos) << drawn.out;
  EXPECT_FALSE(cv::imread(png, cv::IMREAD_COLOR).empty());

  // Nothing there, or nothing to look for.
  auto elsewhere = Ctl({"--json", "query", "where is the fridge?", "--env", "another-house"});
  ASSERT_EQ(elsewhere.exit_code, 0) << elsewhere.err;
  EXPECT_TRUE(Parse(elsewhere)["evidence"].empty());
  auto empty = Ctl({"query", "   "});
  EXPECT_EQ(empty.exit_code, 5);
  EXPECT_NE(empty.err.find("empty"), std::string::npos) << empty.err;
  auto space = Ctl({"query", "the fridge", "--space", "no-such-space"});
  EXPECT_EQ(space.exit_code, 5) << space.err;

  auto d =
      Ctl({"--json", "decompose", "what colour is the cushion on the sofa in the living room?"});
  ASSERT_EQ(d.exit_code, 0) << d.err;
  EXPECT_EQ(Parse(d)["target_object"], "cushion");
  EXPECT_EQ(Parse(d)["relative_objects"], json::array({"sofa"}));
  EXPECT_EQ(Parse(d)["relative_areas"], json::array({"living room"}));
}

}  // namespace
}  // namespace himmctl_test
}  // namespace himm::testing

namespace himm::testing {
namespace himmctl_test {
namespace {

TEST_F(HimmctlTest, ObjectsListAndShowReportASofaThatMovedBetweenEpisodes) {
  // Yesterday and an hour ago: states decay with time (objects.confidence_half_life_s, a day).
  const int64_t now = SystemClock().NowNs(), hour = 3600LL * 1000000000;
  const int64_t monday = now - 24 * hour, tuesday = now - hour;
  const Pose facing_sofa = LevelCamera({3.0, 1.7, 1.2}, M_PI);
  std::vector<RoomObject> moved = RoomObjects();
  moved[1].min = {2.0, 0.0, 0.0};  // the sofa now stands by the south wall
  moved[1].max = {3.8, 0.9, 0.8};
  auto client = ConnectClient(dds_);
  for (auto [id, stamp, objects] :
       {std::tuple{"monday", monday, RoomObjects()}, std::tuple{"tuesday", tuesday, moved}}) {
    Episode e = SampleEpisode(id, "flat");
    e.start_ns = stamp;
    ASSERT_TRUE(client->BeginEpisode(e).ok());
    // A perfect detector's regions; himmd measures their 3D boxes in the masks' depth.
    auto stored = client->Ingest(
        RoomObservation(id, 0, stamp, facing_sofa, PinholeIntrinsics(160, 120, 90), objects, 30));
    ASSERT_TRUE(stored.ok()) << stored.status().ToString();
    ASSERT_TRUE(client->GetMap(id).ok());  // the map builder has taken the view
  }

  auto absent = Ctl({"--json", "objects", "list", "flat", "--label", "sofa", "--state", "absent"});
  ASSERT_EQ(absent.exit_code, 0) << absent.err;
  json list = Parse(absent);
  ASSERT_EQ(list["objects"].size(), 1u) << absent.out;
  const json& sofa = list["objects"][0];
  EXPECT_EQ(sofa["label"], "sofa");
  EXPECT_EQ(sofa["state"], "absent");
  EXPECT_EQ(sofa["state_since_ns"], tuesday);
  EXPECT_EQ(sofa["last_seen_ns"], monday);
  EXPECT_EQ(sofa["sightings"], 1);
  EXPECT_EQ(sofa["absences"], 1);
  // Its last box is where Monday's robot saw it, by the west wall (x < 1 m).
  EXPECT_LT(sofa["box"]["max"][0].get<double>(), 1.2);
  auto text = Ctl({"objects", "list", "flat"});
  EXPECT_NE(text.out.find("absent"), std::string::npos) << text.out;

  const std::string png = tmp_.file("sofa.png");
  auto shown =
      Ctl({"--json", "objects", "show", std::to_string(sofa["id"].get<int64_t>()), "--png", png});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  json h = Parse(shown);
  ASSERT_EQ(h["events"].size(), 2u);
  EXPECT_EQ(h["events"][0]["kind"], "seen");
  EXPECT_EQ(h["events"][0]["episode_id"], "monday");
  EXPECT_EQ(h["events"][1]["kind"], "absent");
  EXPECT_EQ(h["events"][1]["episode_id"], "tuesday");
  EXPECT_EQ(h["map_episode_id"], "tuesday");
  const cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty()) << "not a PNG";
  bool red = false;  // the history's camera poses are drawn in red
  for (int y = 0; y < img.rows && !red; ++y) {
    for (int x = 0; x < img.cols && !red; ++x) {
      const auto& p = img.at<cv::Vec3b>(y, x);
      red = p[2] > 180 && p[1] < 80 && p[0] < 80;
    }
  }
  EXPECT_TRUE(red) << "no pose of the history on the map";

  EXPECT_EQ(Ctl({"objects", "show", "999999"}).exit_code, 4);
  EXPECT_EQ(Ctl({"objects", "list", "flat", "--state", "gone"}).exit_code, 2);
  EXPECT_EQ(Ctl({"objects", "list", "bad env!"}).exit_code, 5);
}

}  // namespace
}  // namespace himmctl_test
}  // namespace himm::testing
