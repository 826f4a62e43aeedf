// One well-formed sample must not poison memory for everyone. Each test sends, over DDS to a
// real himmd (or through himmctl), one input that passed every check the decoders made and
// still broke something for later readers: text that is not UTF-8, a NUL inside an id, ids
// that are paths, a recording that points outside its folder, a truncated JPEG, depth that is
// not a distance, a map render without a pixel budget, a backup that retried for half an
// hour. Each checks the clear refusal and that every later read still works.

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>

#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>

#include "../unit/test_util.h"
#include "harness.h"
#include "himm/common/image_codec.h"

namespace himm::testing {
namespace poisoned_input_test {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

class PoisonedInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    server_ = std::make_unique<Himmd>(db_, dds_, extra_args_);
    server_->Start();
    client_ = ConnectClient(dds_);
    ASSERT_TRUE(client_);
  }
  void TearDown() override {
    if (HasFailure()) std::cerr << "---- himmd log\n" << server_->Log() << "\n";
  }

  ProcessResult Ctl(const std::vector<std::string>& args) { return Himmctl(dds_, args); }

  // himmctl --json `args` exits 0 and prints one JSON document.
  json CtlJson(const std::vector<std::string>& args) {
    std::vector<std::string> all = {"--json"};
    all.insert(all.end(), args.begin(), args.end());
    const ProcessResult r = Ctl(all);
    EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
    try {
      return json::parse(r.out);
    } catch (const json::exception& e) {
      ADD_FAILURE() << "not JSON: " << e.what() << "\n" << r.out;
      return {};
    }
  }

  void Restart() {
    ASSERT_EQ(server_->Stop(SIGTERM), 0);
    server_->Start();
    ASSERT_TRUE(client_->WaitForServer(10000).ok());
  }

  // Runs `sql` on the stopped himmd's database, then starts it again.
  void EditStoppedDatabase(const std::string& sql) {
    ASSERT_EQ(server_->Stop(SIGTERM), 0);
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(db_.c_str(), &db), SQLITE_OK);
    char* error = nullptr;
    const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error);
    EXPECT_EQ(rc, SQLITE_OK) << (error ? error : "");
    sqlite3_free(error);
    sqlite3_close(db);
    server_->Start();
    ASSERT_TRUE(client_->WaitForServer(10000).ok());
  }

  static Rule SampleRule(const std::string& when) {
    Rule r;
    r.key = "check_ready_to_answer";
    r.form = RuleForm::kSituationSuggestion;
    r.when = when;
    r.then = "check that the evidence answers exactly what is asked";
    r.question = "What color is the sofa?";
    return r;
  }

  std::vector<std::string> extra_args_;
  TempDir tmp_;
  std::string db_ = tmp_.file("himm.db");
  wire::DdsOptions dds_;
  std::unique_ptr<Himmd> server_;
  std::unique_ptr<client::Client> client_;
};

// Was answered OK; from then on rules list, rules query and every import failed with
// DATA_LOSS for every client, after a restart too.
TEST_F(PoisonedInputTest, ARuleThatIsNotUtf8IsRefusedAndTheRulesStayReadable) {
  ASSERT_TRUE(client_->ImportRules({SampleRule("ready to answer")}).ok());
  auto bad = client_->ImportRules({SampleRule("ready to answer"), SampleRule("see \xff\xfe sofa")});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), Code::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("rules[1].when: text is not UTF-8 (byte 0xff at offset 4"),
            std::string::npos)
      << bad.status().message();
  const json rules = CtlJson({"rules", "list"});
  EXPECT_EQ(rules.size(), 1u) << rules.dump();
  EXPECT_TRUE(client_->ImportRules({SampleRule("the robot stands before the red sofa")}).ok());
  Restart();
  EXPECT_EQ(CtlJson({"rules", "list"}).size(), 2u);
  EXPECT_EQ(CtlJson({"status", "--check"})["integrity"], "ok");
}

// Was answered OK; then himmctl --json episodes list, episodes show and export aborted
// (nlohmann type_error 316) for every operator.
TEST_F(PoisonedInputTest, AnInstructionThatIsNotUtf8IsRefusedAndEpisodesListAsJson) {
  Episode e = SampleEpisode("ep-text");
  e.instruction = "What \xff\xfe color?";
  auto begun = client_->BeginEpisode(e);
  ASSERT_FALSE(begun.ok());
  EXPECT_EQ(begun.status().code(), Code::kInvalidArgument);
  EXPECT_NE(begun.status().message().find("instruction: text is not UTF-8 (byte 0xff at offset 5"),
            std::string::npos)
      << begun.status().message();
  e.instruction = "What colour is the café's sofa? 沙发";
  ASSERT_TRUE(client_->BeginEpisode(e).ok());
  const json listed = CtlJson({"episodes", "list"});
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0]["instruction"], e.instruction);
  EXPECT_EQ(CtlJson({"episodes", "show", "ep-text"})["instruction"], e.instruction);
}

// A store written before the check: an instruction and a rule holding ff fe, and a rule
// whose body is no protobuf at all. Opening it mends the first two; the third is skipped by
// every read and named by status --check until it is deleted.
TEST_F(PoisonedInputTest, TextStoredBeforeTheCheckIsMendedAtStartAndACorruptRuleSkipped) {
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep-old")).ok());
  ASSERT_TRUE(
      client_->ImportRules({SampleRule("first"), SampleRule("second"), SampleRule("third")}).ok());
  const json before = CtlJson({"rules", "list"});
  ASSERT_EQ(before.size(), 3u);
  std::map<std::string, std::string> id_of;
  for (const json& r : before) id_of[r["when"]] = r["rule_id"];
  EditStoppedDatabase(
      "UPDATE episodes SET instruction = CAST(X'57686174fffe' AS TEXT); "
      "UPDATE rules SET body = X'0a07fffe20736f6661120178' WHERE uid = '" +
      id_of["first"] + "'; UPDATE rules SET body = X'ff' WHERE uid = '" + id_of["second"] +
      "'; ALTER TABLE regions DROP COLUMN source; PRAGMA user_version = 8;");  // as version 8
  EXPECT_NE(server_->Log().find("event=text_repaired column=episodes.instruction values=1"),
            std::string::npos);
  EXPECT_NE(server_->Log().find("event=text_unrepaired column=rules.body"), std::string::npos);
  EXPECT_EQ(CtlJson({"episodes", "show", "ep-old"})["instruction"], "What\xef\xbf\xbd\xef\xbf\xbd");
  const json after = CtlJson({"rules", "list"});
  ASSERT_EQ(after.size(), 2u) << after.dump();
  std::set<std::string> whens;
  for (const json& r : after) whens.insert(r["when"]);
  EXPECT_EQ(whens, (std::set<std::string>{"\xef\xbf\xbd\xef\xbf\xbd sofa", "third"}));
  EXPECT_TRUE(CtlJson({"rules", "query", "What color is the sofa?"}).contains("rules"));
  EXPECT_TRUE(client_->ImportRules({SampleRule("fourth")}).ok()) << "imports go on";
  const ProcessResult check = Ctl({"--json", "status", "--check"});
  EXPECT_EQ(check.exit_code, 1) << check.out << check.err;
  EXPECT_NE(check.out.find("rules.body of '" + id_of["second"] + "' does not parse"),
            std::string::npos)
      << check.out;
  ASSERT_EQ(Ctl({"rules", "delete", id_of["second"]}).exit_code, 0);
  EXPECT_EQ(CtlJson({"status", "--check"})["integrity"], "ok");
}

// Ids that are paths were accepted (and "ep\0hidden" was stored as "ep"): they are refused
// at the edge, from himmctl's recordings as from any client.
TEST_F(PoisonedInputTest, IdsAreNamesNotPaths) {
  for (const std::string id : {"..", "/etc/passwd", "../../x", ".hidden", "a/b"}) {
    auto r = client_->BeginEpisode(SampleEpisode(id));
    ASSERT_FALSE(r.ok()) << id;
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument) << id;
    EXPECT_NE(r.status().message().find("is not a name"), std::string::npos)
        << r.status().message();
  }
  Episode robot = SampleEpisode("ep-ok", "env-a", "../robot");
  EXPECT_EQ(client_->BeginEpisode(robot).status().code(), Code::kInvalidArgument);
  EXPECT_EQ(CtlJson({"episodes", "list"}).size(), 0u);
}

// A recording is read as its author wrote it or not at all: a NUL in an id is refused, not
// cut at; a file path must stay inside the recording's folder.
TEST_F(PoisonedInputTest, HimmctlRefusesRecordingsThatPointOutsideOrHideANul) {
  const std::string dir = tmp_.file("recorded");
  MakeEpisode(dir, {"--steps", "2", "--episode-id", "ep-rec"});
  const fs::path file = fs::path(dir) / "episode.json";
  json original;
  std::ifstream(file) >> original;
  auto ingest_with = [&](const std::function<void(json&)>& edit) {
    json j = original;
    edit(j);
    std::ofstream(file) << j.dump(1);
    return Ctl({"ingest", dir});
  };
  const ProcessResult nul =
      ingest_with([](json& j) { j["episode"]["episode_id"] = std::string("ep\0hidden", 9); });
  EXPECT_NE(nul.exit_code, 0);
  EXPECT_NE(nul.err.find("episode.json.episode.episode_id holds a NUL character at byte 2"),
            std::string::npos)
      << nul.err;
  for (const std::string path : {"../../../../etc/hostname", "/etc/hostname"}) {
    const ProcessResult outside = ingest_with([&](json& j) { j["steps"][0]["rgb"] = path; });
    EXPECT_NE(outside.exit_code, 0) << path;
    EXPECT_NE(outside.err.find("is not a path inside the recording's folder"), std::string::npos)
        << outside.err;
  }
  fs::create_symlink("/etc", fs::path(dir) / "rgb" / "up");
  const ProcessResult linked =
      ingest_with([](json& j) { j["steps"][0]["rgb"] = "rgb/up/hostname"; });
  EXPECT_NE(linked.exit_code, 0);
  EXPECT_NE(linked.err.find("outside the recording's folder"), std::string::npos) << linked.err;
  EXPECT_EQ(CtlJson({"episodes", "list"}).size(), 0u) << "nothing was sent";
  // A rules file with a NUL inside a rule's text is refused too.
  const std::string rules = tmp_.file("rules.json");
  std::ofstream(rules) << json{
      {"format", "himm-rules"},
      {"version", 1},
      {"rules",
       {{{"key", "check_ready_to_answer"},
         {"form", "situation_suggestion"},
         {"when", std::string("ready\0 hidden", 13)},
         {"then", "check"}}}}}.dump();
  const ProcessResult import = Ctl({"rules", "import", rules});
  EXPECT_NE(import.exit_code, 0);
  EXPECT_NE(import.err.find("when holds a NUL character at byte 5"), std::string::npos)
      << import.err;
  ASSERT_EQ(ingest_with([](json&) {}).exit_code, 0) << "the recording as written goes in";
}

// A JPEG cut to half its length was accepted (libjpeg fills the rest grey); f32 depth of
// NaN, inf, -5 and 1e38 was accepted.
TEST_F(PoisonedInputTest, ImagesAndDepthAreCheckedWhole) {
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep-img")).ok());
  Observation cut = SampleObservation("ep-img", 0, 320, 240);
  cut.rgb.data.resize(cut.rgb.data.size() / 2);
  auto r = client_->Ingest(cut);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
  EXPECT_NE(r.status().message().find("not a whole JPEG"), std::string::npos)
      << r.status().message();
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                    -5.0f, 1e38f}) {
    Observation o = SampleObservation("ep-img", 0);
    cv::Mat depth(48, 64, CV_32FC1, cv::Scalar(1.5f));
    depth.at<float>(10, 20) = bad;
    o.depth = {ImageEncoding::kFloat32M, std::vector<uint8_t>(depth.datastart, depth.dataend)};
    auto d = client_->Ingest(o);
    ASSERT_FALSE(d.ok()) << bad;
    EXPECT_NE(d.status().message().find("depth f32_m pixel (20, 10)"), std::string::npos)
        << d.status().message();
  }
  Observation fine = SampleObservation("ep-img", 0);
  cv::Mat depth(48, 64, CV_32FC1, cv::Scalar(1.5f));
  depth.at<float>(10, 20) = 0;  // no reading
  fine.depth = {ImageEncoding::kFloat32M, std::vector<uint8_t>(depth.datastart, depth.dataend)};
  auto ok = client_->Ingest(fine);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(client_->GetEpisode("ep-img")->observation_count, 1u);
}

// libjpeg's and libpng's warnings went to himmd's stderr as lines of their own among its
// key=value log; now each is a log line too.
TEST_F(PoisonedInputTest, LibraryMessagesReachTheLogAsItsOwnLines) {
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep-lib")).ok());
  Observation o = SampleObservation("ep-lib", 0);
  // A PNG with a tEXt chunk whose CRC is wrong, after IHDR: libpng decodes it and warns.
  cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(40, 80, 120));
  o.rgb = *EncodeRgb(bgr, ImageEncoding::kPng);
  const std::vector<uint8_t> chunk = {0,   0,   0,   10,  't', 'E', 'X', 't', 'C', 'o', 'm',
                                      'm', 'e', 'n', 't', 0,   'h', 'i', 1,   2,   3,   4};
  o.rgb.data.insert(o.rgb.data.begin() + 33, chunk.begin(), chunk.end());
  auto r = client_->Ingest(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  // Cut short: libpng's error, and the observation refused.
  Observation cut = SampleObservation("ep-lib", 1);
  cut.rgb = *EncodeRgb(bgr, ImageEncoding::kPng);
  cut.rgb.data.resize(cut.rgb.data.size() - 30);
  EXPECT_EQ(client_->Ingest(cut).status().code(), Code::kInvalidArgument);
  ASSERT_EQ(server_->Stop(SIGTERM), 0);
  const std::string log = server_->Log();
  EXPECT_NE(log.find("event=library_log source=stderr msg='libpng warning: tEXt: CRC error'"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("msg='libpng error: PNG input buffer is incomplete'"), std::string::npos);
  std::istringstream lines(log);
  const std::regex structured(R"(^ts=\S+ level=\w+ .*)");
  for (std::string line; std::getline(lines, line);) {
    if (line.empty()) continue;
    EXPECT_TRUE(std::regex_match(line, structured)) << "an unstructured line: " << line;
  }
  server_->Start();
}

// Whether this tree (himmd with it) is built with a sanitizer that keeps freed memory in
// quarantine and shadows every byte: resident memory then says nothing about himm's own.
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#elif defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif

// Resident memory of himmd (VmRSS or VmHWM), from /proc.
size_t ProcMemory(pid_t pid, const std::string& key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key + ":", 0) == 0) return std::stoull(line.substr(key.size() + 1)) * 1024;
  }
  return 0;
}

// Six observations spanning 70 m rendered at 32 pixels a cell as a 28,672 x 30,720 PNG:
// 2.67 GB and 8 s a request, and four at once ran himmd out of memory. Now each is drawn
// within limits.max_render_pixels, two at a time, and the memory is handed back.
TEST_F(PoisonedInputTest, AMapSpanning70MetresRendersWithinThePixelBudget) {
  ASSERT_TRUE(client_->BeginEpisode(SampleEpisode("ep-far")).ok());
  for (uint32_t step = 0; step < 6; ++step) {
    Observation o = SampleObservation("ep-far", step);
    o.pose.position = {14.0 * step, step % 2 == 0 ? 0.0 : 40.0, 1.2};
    ASSERT_TRUE(client_->Ingest(o).ok());
  }
  ASSERT_TRUE(client_->GetMap("ep-far").ok());
  const size_t rss_before = ProcMemory(server_->pid(), "VmRSS");
  MapRequest big;
  big.include_png = true;
  big.pixels_per_cell = 32;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::future<Result<MapView>>> renders;
  for (int i = 0; i < 4; ++i) {
    renders.push_back(std::async(std::launch::async, [&] {
      return client_->GetMap("ep-far", big, client::CallOptions{60000});
    }));
  }
  for (auto& f : renders) {
    auto m = f.get();
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    const cv::Mat png = cv::imdecode(m->png, cv::IMREAD_COLOR);
    ASSERT_FALSE(png.empty());
    EXPECT_GT(m->width * 32u, 1500u) << "the asked scale was past the budget";
    EXPECT_LT(m->png_pixels_per_cell, 32.0);
    EXPECT_GE(m->png_pixels_per_cell, 1.0);
    // The map part is within the default budget; the legend panel is 190 pixels wide.
    EXPECT_LE(static_cast<size_t>(png.cols - 190) * png.rows, size_t{8} << 20)
        << png.cols << "x" << png.rows;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const size_t peak = ProcMemory(server_->pid(), "VmHWM");
  const size_t rss_after = ProcMemory(server_->pid(), "VmRSS");
  std::cerr << "4 renders at 32 pixels a cell: " << seconds << " s; himmd resident "
            << (rss_before >> 20) << " MiB before, " << (rss_after >> 20) << " MiB after, peak "
            << (peak >> 20) << " MiB\n";
  if (!kSanitized) {
    EXPECT_LT(peak, size_t{600} << 20) << "himmd's peak resident memory";
    EXPECT_LT(rss_after, rss_before + (size_t{64} << 20))
        << "before " << rss_before << " after " << rss_after;
  }
  // himmctl alone: Fast DDS 2.9 does not send a fragmented reply while two filtered readers
  // match (docs/robustness.md).
  client_.reset();
  const ProcessResult cli =
      Ctl({"map", "render", "ep-far", "-o", tmp_.file("far.png"), "--scale", "32"});
  ASSERT_EQ(cli.exit_code, 0) << cli.err;
  EXPECT_NE(cli.out.find("past himmd's render budget (limits.max_render_pixels)"),
            std::string::npos)
      << cli.out;
}

// himmctl backup to a path himmd cannot open was answered UNAVAILABLE and retried about
// once a second for 30 minutes; a dangling symbolic link was replaced.
TEST_F(PoisonedInputTest, BackupFailuresAreFinalAndLinksAreNeverReplaced) {
  const auto t0 = std::chrono::steady_clock::now();
  const ProcessResult proc = Ctl({"backup", "/proc/himm-backup.db"});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(proc.exit_code, 1) << proc.err;
  EXPECT_NE(proc.err.find("FAILED_PRECONDITION"), std::string::npos) << proc.err;
  EXPECT_NE(proc.err.find("procfs"), std::string::npos) << proc.err;
  EXPECT_LT(seconds, 20.0) << "no retries";
  const std::string link = tmp_.file("link.db");
  fs::create_symlink(tmp_.file("nowhere/target.db"), link);
  const ProcessResult dangling = Ctl({"backup", link});
  EXPECT_NE(dangling.exit_code, 0);
  EXPECT_NE(dangling.err.find("is a symbolic link"), std::string::npos) << dangling.err;
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(link)));
  ASSERT_EQ(Ctl({"backup", tmp_.file("copy.db")}).exit_code, 0);
}

}  // namespace
}  // namespace poisoned_input_test
}  // namespace himm::testing
