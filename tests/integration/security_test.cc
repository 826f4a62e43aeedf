// DDS Security end to end: keystores made by himm-keystore, himmd and himmctl as
// their own processes, each test on its own domain and partition.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <linux/if_packet.h>
#include <net/ethernet.h>
#include <net/if.h>
#include <netinet/ip.h>
#include <netinet/udp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "himm/common/mutex.h"

#include "../unit/test_util.h"
#include "harness.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "small_fleet.h"
#include "topic_reader.h"

namespace himm::testing {
namespace security_test {
namespace {

namespace fs = std::filesystem;

// Captures the UDP payloads that cross the loopback interface to one DDS domain's ports
// (7400 + 250 * domain, 250 ports), with a raw packet socket (root, as in CI).
class LoopbackCapture {
 public:
  explicit LoopbackCapture(int domain)
      : low_(7400 + 250 * domain), high_(7400 + 250 * domain + 249) {
    fd_ = ::socket(AF_PACKET, SOCK_RAW, htons(ETH_P_ALL));
    if (fd_ < 0) return;
    sockaddr_ll at{};
    at.sll_family = AF_PACKET;
    at.sll_protocol = htons(ETH_P_ALL);
    at.sll_ifindex = static_cast<int>(if_nametoindex("lo"));
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&at), sizeof at) != 0) {
      ::close(fd_);
      fd_ = -1;
      return;
    }
    thread_ = std::thread([this] { Loop(); });
  }
  ~LoopbackCapture() { Stop(); }
  bool ok() const { return fd_ >= 0; }

  // Stops capturing; returns the payloads seen.
  std::vector<std::string> Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    MutexLock lock(mu_);
    return payloads_;
  }

 private:
  void Loop() {
    std::vector<char> frame(1 << 16);
    while (!stop_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = ::recv(fd_, frame.data(), frame.size(), 0);
      constexpr size_t kEth = sizeof(ether_header);
      if (n < static_cast<ssize_t>(kEth + sizeof(iphdr) + sizeof(udphdr))) continue;
      // Copied out: the headers in the frame are not aligned for their structs.
      ether_header eth;
      std::memcpy(&eth, frame.data(), sizeof eth);
      if (ntohs(eth.ether_type) != ETHERTYPE_IP) continue;
      iphdr ip;
      std::memcpy(&ip, frame.data() + kEth, sizeof ip);
      if (ip.protocol != IPPROTO_UDP) continue;
      const size_t udp_at = kEth + ip.ihl * 4u;
      if (static_cast<size_t>(n) < udp_at + sizeof(udphdr)) continue;
      udphdr udp;
      std::memcpy(&udp, frame.data() + udp_at, sizeof udp);
      const int port = ntohs(udp.dest);
      if (port < low_ || port > high_) continue;
      MutexLock lock(mu_);
      payloads_.emplace_back(frame.data() + udp_at + sizeof(udphdr),
                             static_cast<size_t>(n) - udp_at - sizeof(udphdr));
    }
  }

  const int low_, high_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  Mutex mu_;
  std::vector<std::string> payloads_ HIMM_GUARDED_BY(mu_);
};

bool AnyContains(const std::vector<std::string>& payloads, const std::string& needle) {
  return std::any_of(payloads.begin(), payloads.end(),
                     [&](const std::string& p) { return p.find(needle) != std::string::npos; });
}

class SecurityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dds_ = IsolatedDds();
    keystore_ = tmp_.file("keystore");
    Keystore({"create", keystore_});
    for (const auto& [enclave, role] :
         {std::pair{"/himm/server", "server"}, std::pair{"/himm/robots/r1", "robot"},
          std::pair{"/himm/robots/r2", "robot"}, std::pair{"/himm/admins/ops", "admin"}}) {
      Keystore({"add", keystore_, enclave, "--role", role, "--partition", dds_.partition});
    }
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), As("/himm/server"));
    server_->Start();
  }

  static void Keystore(const std::vector<std::string>& args) {
    std::vector<std::string> all = {std::string(HIMM_KEYSTORE_TOOL)};
    all.insert(all.end(), args.begin(), args.end());
    const ProcessResult r = himm::Run("/bin/bash", all);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }

  // The test's DDS options under `enclave` of `keystore` (default: the fleet's).
  wire::DdsOptions As(const std::string& enclave, std::string keystore = "") const {
    wire::DdsOptions d = dds_;
    d.security.enable = true;
    d.security.keystore = keystore.empty() ? keystore_ : keystore;
    d.security.enclave = enclave;
    return d;
  }

  // himmctl with a short deadline, and how long it took.
  ProcessResult Ctl(const wire::DdsOptions& dds, std::vector<std::string> args,
                    double* seconds = nullptr) {
    args.insert(args.begin(), {"--timeout", "4000"});
    const auto start = std::chrono::steady_clock::now();
    ProcessResult r = Himmctl(dds, args);
    if (seconds != nullptr) {
      *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    return r;
  }

  TempDir tmp_;
  wire::DdsOptions dds_;
  std::string keystore_;
  std::unique_ptr<Himmd> server_;
};

TEST_F(SecurityTest, TheFleetsIdentitiesAreServed) {
  for (const char* enclave : {"/himm/robots/r1", "/himm/admins/ops"}) {
    const ProcessResult r = Ctl(As(enclave), {"--json", "status"});
    ASSERT_EQ(r.exit_code, 0) << enclave << ": " << r.err << "\n" << server_->Log();
    EXPECT_EQ(nlohmann::json::parse(r.out)["episodes"], 0);
  }
  EXPECT_NE(server_->Log().find("event=security_on"), std::string::npos);
  EXPECT_NE(server_->Log().find("event=authenticated"), std::string::npos);
}

// The environments' views under DDS Security: the keystore's permissions let himmd publish
// them and the operator's identity read them, as RViz on the operator's machine does.
TEST_F(SecurityTest, AnOperatorReadsTheViewsUnderItsIdentity) {
  MakeEpisode(tmp_.file("rec"),
              {"--steps", "4", "--episode-id", "ep-view", "--robot", "r1", "--env", "flat-3"});
  const ProcessResult ingested =
      Ctl(As("/himm/robots/r1"), {"--json", "ingest", "--no-progress", tmp_.file("rec")});
  ASSERT_EQ(ingested.exit_code, 0) << ingested.err << server_->Log();
  TopicReader<nav_msgs::msg::OccupancyGrid, nav_msgs::msg::OccupancyGridPubSubType> grid(
      As("/himm/admins/ops"), "rt/himm/views/flat_3/map", wire::TopicReaderQos(1));
  const auto grids = grid.WaitFor(1, 30000);
  ASSERT_GE(grids.size(), 1u) << server_->Log();
  EXPECT_GT(grids[0].info().width(), 0u);
  EXPECT_EQ(server_->Log().find("event=view_refused"), std::string::npos) << server_->Log();
}

TEST_F(SecurityTest, ParticipantsWithoutTheFleetsCertificatesGetNoAnswer) {
  // No security at all: the secured himmd does not even show itself.
  double seconds = 0;
  ProcessResult plain = Ctl(dds_, {"status"}, &seconds);
  EXPECT_EQ(plain.exit_code, 3) << plain.out << plain.err;
  EXPECT_LT(seconds, 30);

  // Well-formed certificates under the same enclave names, from another CA.
  const std::string other = tmp_.file("other-keystore");
  Keystore({"create", other});
  Keystore({"add", other, "/himm/admins/ops", "--role", "admin", "--partition", dds_.partition});
  ProcessResult foreign = Ctl(As("/himm/admins/ops", other), {"status"}, &seconds);
  EXPECT_EQ(foreign.exit_code, 3) << foreign.out << foreign.err;
  EXPECT_LT(seconds, 30);
  EXPECT_NE(server_->Log().find("event=authentication_refused"), std::string::npos)
      << server_->Log();

  // And the fleet's own identities still work afterwards.
  EXPECT_EQ(Ctl(As("/himm/robots/r1"), {"status"}).exit_code, 0);
}

TEST_F(SecurityTest, AnExpiredCertificateIsRefused) {
  Keystore({"add", keystore_, "/himm/robots/old", "--role", "robot", "--partition", dds_.partition,
            "--not-before", "20200101000000Z", "--not-after", "20210101000000Z"});
  double seconds = 0;
  ProcessResult r = Ctl(As("/himm/robots/old"), {"status"}, &seconds);
  EXPECT_NE(r.exit_code, 0) << r.out;
  EXPECT_LT(seconds, 30);
  EXPECT_EQ(r.out.find("episodes"), std::string::npos) << "an expired identity was answered";
}

// Revoking r2 re-issues everyone else's permissions under a new permissions CA: after the
// restart r1 is served as before, and r2 with the files it kept gets no answer.
TEST_F(SecurityTest, ARevokedRobotIsRefusedAndTheOthersStayServed) {
  const std::string kept = tmp_.file("r2-kept");
  fs::create_directories(kept + "/enclaves/himm/robots");
  fs::copy(keystore_ + "/enclaves/himm/robots/r2", kept + "/enclaves/himm/robots/r2",
           fs::copy_options::recursive);
  ASSERT_EQ(Ctl(As("/himm/robots/r2"), {"status"}).exit_code, 0);
  Keystore({"revoke", keystore_, "/himm/robots/r2"});
  EXPECT_FALSE(fs::exists(keystore_ + "/enclaves/himm/robots/r2"));
  server_.reset();
  server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), As("/himm/server"));
  server_->Start();

  ProcessResult r1 = Ctl(As("/himm/robots/r1"), {"status"});
  EXPECT_EQ(r1.exit_code, 0) << r1.out << r1.err << server_->Log();
  double seconds = 0;
  ProcessResult r2 = Ctl(As("/himm/robots/r2", kept), {"status"}, &seconds);
  EXPECT_EQ(r2.exit_code, 3) << r2.out << r2.err;
  EXPECT_LT(seconds, 30);
  EXPECT_NE(server_->Log().find("event=authentication_refused"), std::string::npos)
      << server_->Log();
}

// Permissive: an identity whose files are missing runs without security and says so on
// stderr; stdout stays JSON alone. The plain run reaches no secured himmd.
TEST_F(SecurityTest, PermissiveRunsPlainWhenItsFilesAreMissingAndSaysSoOnStderr) {
  ::setenv("ROS_SECURITY_STRATEGY", "Permissive", 1);
  ProcessResult r = Ctl(As("/himm/robots/nobody"), {"--json", "status"});
  ::unsetenv("ROS_SECURITY_STRATEGY");
  EXPECT_EQ(r.exit_code, 3) << r.out << r.err;
  EXPECT_NE(r.err.find("event=security_off strategy=Permissive"), std::string::npos) << r.err;
  EXPECT_TRUE(nlohmann::json::accept(r.out)) << "stdout is not JSON alone: " << r.out;
}

TEST_F(SecurityTest, ARobotMayNotCallTheAdminServicesOrActions) {
  ProcessResult del = Ctl(As("/himm/robots/r1"), {"--json", "episodes", "delete", "ep-1"});
  EXPECT_EQ(del.exit_code, 6) << del.out << del.err;
  EXPECT_NE(del.out.find("PERMISSION_DENIED"), std::string::npos) << del.out;
  EXPECT_NE(del.out.find("delete_episode"), std::string::npos) << del.out;
  // The same call from an admin reaches himmd (and finds nothing to delete).
  ProcessResult admin = Ctl(As("/himm/admins/ops"), {"episodes", "delete", "ep-1"});
  EXPECT_EQ(admin.exit_code, 4) << admin.out << admin.err;
  // The actions too: their services, feedback and status topics are granted to admins only.
  ProcessResult extract = Ctl(As("/himm/robots/r1"), {"--json", "rules", "extract"});
  EXPECT_EQ(extract.exit_code, 6) << extract.out << extract.err;
  EXPECT_NE(extract.out.find("distill_rules/_action/"), std::string::npos) << extract.out;
  ProcessResult admin_extract = Ctl(As("/himm/admins/ops"), {"--json", "rules", "extract"});
  EXPECT_EQ(admin_extract.exit_code, 0) << admin_extract.out << admin_extract.err;
  EXPECT_NE(admin_extract.out.find("\"canceled\": false"), std::string::npos) << admin_extract.out;
}

// Robot r1 and robot r2 each store their own episode; r1 can read r2's but not begin,
// ingest into, end or delete it; the admin can delete it. himmd's audit log names each
// refusal, and r2's episode is unchanged by all of them.
TEST_F(SecurityTest, ARobotWritesOnlyItsOwnEpisodes) {
  MakeEpisode(tmp_.file("rec-a"), {"--steps", "3", "--episode-id", "ep-a", "--robot", "r1"});
  MakeEpisode(tmp_.file("rec-b"), {"--steps", "3", "--episode-id", "ep-b", "--robot", "r2"});
  const wire::DdsOptions r1 = As("/himm/robots/r1");
  const wire::DdsOptions admin = As("/himm/admins/ops");
  ProcessResult own = Ctl(r1, {"ingest", "--no-progress", tmp_.file("rec-a")});
  ASSERT_EQ(own.exit_code, 0) << own.err << server_->Log();
  ProcessResult theirs =
      Ctl(As("/himm/robots/r2"), {"ingest", "--no-progress", tmp_.file("rec-b")});
  ASSERT_EQ(theirs.exit_code, 0) << theirs.err << server_->Log();

  // r1 replaying r2's recording: the episode names robot r2.
  ProcessResult begin = Ctl(r1, {"--json", "ingest", "--no-progress", tmp_.file("rec-b")});
  EXPECT_EQ(begin.exit_code, 6) << begin.out << begin.err;
  EXPECT_NE(begin.out.find("PERMISSION_DENIED"), std::string::npos) << begin.out;
  EXPECT_NE(begin.out.find("robot 'r1'"), std::string::npos) << begin.out;
  // The same recording under r1's own name, into r2's episode id.
  MakeEpisode(tmp_.file("rec-c"), {"--steps", "2", "--episode-id", "ep-b", "--robot", "r1"});
  ProcessResult into = Ctl(r1, {"--json", "ingest", "--no-progress", tmp_.file("rec-c")});
  EXPECT_EQ(into.exit_code, 6) << into.out << into.err;
  EXPECT_NE(into.out.find("belongs to robot 'r2'"), std::string::npos) << into.out;

  // Direct calls: reading r2's episode works, writing into it does not.
  auto client = ConnectClient(r1);
  ASSERT_NE(client, nullptr);
  Result<StoredObservation> read = client->GetObservation("ep-b", 0, /*include_images=*/true);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  Observation forged = read->observation;
  forged.step = 50;
  Result<IngestResult> ingest = client->Ingest(forged);
  EXPECT_EQ(ingest.status().code(), Code::kPermissionDenied) << ingest.status().ToString();
  EXPECT_NE(ingest.status().message().find("episode 'ep-b'"), std::string::npos);
  Result<bool> end = client->EndEpisode("ep-b", Outcome{Success::kNo, true, "forged", 0});
  EXPECT_EQ(end.status().code(), Code::kPermissionDenied) << end.status().ToString();
  client.reset();
  ProcessResult del = Ctl(r1, {"--json", "episodes", "delete", "ep-b"});
  EXPECT_EQ(del.exit_code, 6) << del.out << del.err;

  // Nothing changed: r2's episode has its 3 observations and its own outcome.
  ProcessResult show = Ctl(admin, {"--json", "episodes", "show", "ep-b"});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const nlohmann::json episode = nlohmann::json::parse(show.out);
  EXPECT_EQ(episode["observation_count"], 3) << show.out;
  EXPECT_EQ(episode["robot_id"], "r2");
  EXPECT_EQ(show.out.find("forged"), std::string::npos) << show.out;

  ProcessResult admin_del = Ctl(admin, {"episodes", "delete", "ep-b"});
  EXPECT_EQ(admin_del.exit_code, 0) << admin_del.out << admin_del.err;

  const std::string log = server_->Log();
  size_t denials = 0;
  for (size_t at = log.find("event=denied"); at != std::string::npos;
       at = log.find("event=denied", at + 1)) {
    ++denials;
  }
  EXPECT_EQ(denials, 4u) << log;  // begin, begin, ingest, end
  EXPECT_NE(log.find("event=denied service=ingest_observation identity=\"robot 'r1'\""),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("event=episode_deleted episode=ep-b"), std::string::npos) << log;
  EXPECT_NE(log.find("identity=\"admin"), std::string::npos) << log;
}

// The instruction of the recorded episode and the start of its JPEG images (start of image
// and the JFIF header: 11 bytes, which ciphertext does not repeat by chance) travel in
// plaintext without security and not at all with it; the plain run shows that the check
// would see them.
TEST_F(SecurityTest, ASecureRunCarriesNoPlaintextAndAPlainRunDoes) {
  MakeEpisode(tmp_.file("recorded"), {"--steps", "3", "--episode-id", "ep-capture"});
  const std::string instruction = "What color is the refrigerator?";
  const std::string jpeg_start("\xFF\xD8\xFF\xE0\x00\x10JFIF\x00", 11);

  LoopbackCapture secure_capture(dds_.domain);
  ASSERT_TRUE(secure_capture.ok()) << "a raw packet socket needs root";
  ProcessResult secure = Ctl(As("/himm/admins/ops"), {"ingest", tmp_.file("recorded")});
  ASSERT_EQ(secure.exit_code, 0) << secure.err;
  const std::vector<std::string> encrypted = secure_capture.Stop();

  wire::DdsOptions plain_dds = dds_;
  plain_dds.domain = (dds_.domain + 100) % 230;
  Himmd plain_server(tmp_.file("plain.db"), plain_dds);
  plain_server.Start();
  LoopbackCapture plain_capture(plain_dds.domain);
  ASSERT_TRUE(plain_capture.ok());
  ProcessResult plain = Ctl(plain_dds, {"ingest", tmp_.file("recorded")});
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  const std::vector<std::string> clear = plain_capture.Stop();

  ASSERT_GT(encrypted.size(), 10u) << "the capture saw no traffic of the secure run";
  EXPECT_FALSE(AnyContains(encrypted, instruction)) << "the instruction crossed in plaintext";
  EXPECT_FALSE(AnyContains(encrypted, jpeg_start)) << "an image crossed in plaintext";
  EXPECT_TRUE(AnyContains(clear, instruction)) << "the check cannot see a plaintext instruction";
  EXPECT_TRUE(AnyContains(clear, jpeg_start)) << "the check cannot see a plaintext JPEG";
}

// himm-sim fleet --secure: a keystore of its own, himmd and every robot under their own
// identity, and the same results as the plain run of the same seed.
TEST(SecureFleetTest, RunsTheSameDemoUnderEveryRobotsOwnIdentity) {
  TempDir tmp;
  auto fleet = [&](const std::string& out, bool secure) {
    return RunSmallFleet(
        out, IsolatedDds(),
        secure ? std::vector<std::string>{"--secure"} : std::vector<std::string>{});
  };

  const std::string secure_out = tmp.file("secure"), plain_out = tmp.file("plain");
  const ProcessResult secure = fleet(secure_out, true);
  ASSERT_EQ(secure.exit_code, 0) << secure.out << secure.err;
  EXPECT_NE(secure.out.find("DDS Security on"), std::string::npos) << secure.out;
  const ProcessResult plain = fleet(plain_out, false);
  ASSERT_EQ(plain.exit_code, 0) << plain.out << plain.err;

  for (const char* enclave :
       {"/himm/server", "/himm/admins/fleet", "/himm/robots/robot-0", "/himm/robots/robot-1"}) {
    EXPECT_TRUE(fs::exists(secure_out + "/keystore/enclaves" + enclave + "/permissions.p7s"))
        << enclave;
  }
  const std::string log = ReadTextFile(secure_out + "/himmd.log");
  EXPECT_NE(log.find("event=security_on"), std::string::npos) << log;
  EXPECT_EQ(log.find("event=denied"), std::string::npos) << log;
  EXPECT_EQ(ReadTextFile(plain_out + "/himmd.log").find("event=security_on"), std::string::npos);
  // Each robot stored its episodes under its own identity, which ownership checked.
  const std::string results = ReadTextFile(secure_out + "/results.jsonl");
  EXPECT_NE(results.find("\"robot_id\":\"robot-1\""), std::string::npos);
  EXPECT_EQ(results, ReadTextFile(plain_out + "/results.jsonl"));
}

}  // namespace
}  // namespace security_test
}  // namespace himm::testing
