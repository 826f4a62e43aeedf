// DDS Security end to end: keystores made by deploy/himm-keystore, himmd and himmctl as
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
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "../unit/test_util.h"
#include "harness.h"

namespace himm::testing {
namespace {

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
    std::lock_guard lock(mu_);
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
      std::lock_guard lock(mu_);
      payloads_.emplace_back(frame.data() + udp_at + sizeof(udphdr),
                             static_cast<size_t>(n) - udp_at - sizeof(udphdr));
    }
  }

  const int low_, high_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mu_;
  std::vector<std::string> payloads_;  // GUARDED_BY(mu_)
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
          std::pair{"/himm/admins/ops", "admin"}}) {
      Keystore({"add", keystore_, enclave, "--role", role, "--partition", dds_.partition});
    }
    server_ = std::make_unique<Himmd>(tmp_.file("himm.db"), As("/himm/server"));
    server_->Start();
  }

  static void Keystore(const std::vector<std::string>& args) {
    std::vector<std::string> all = {std::string(HIMM_SOURCE_DIR) + "/deploy/himm-keystore"};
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

TEST_F(SecurityTest, ARobotMayNotCallTheAdminServices) {
  ProcessResult del = Ctl(As("/himm/robots/r1"), {"--json", "episodes", "delete", "ep-1"});
  EXPECT_EQ(del.exit_code, 6) << del.out << del.err;
  EXPECT_NE(del.out.find("PERMISSION_DENIED"), std::string::npos) << del.out;
  EXPECT_NE(del.out.find("delete_episode"), std::string::npos) << del.out;
  // The same call from an admin reaches himmd (and finds nothing to delete).
  ProcessResult admin = Ctl(As("/himm/admins/ops"), {"episodes", "delete", "ep-1"});
  EXPECT_EQ(admin.exit_code, 4) << admin.out << admin.err;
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

}  // namespace
}  // namespace himm::testing
