// /diagnostics as rqt_robot_monitor and the diagnostic aggregator read it: a plain DDS reader
// of diagnostic_msgs/DiagnosticArray (VOLATILE, as ROS 2's default subscription is) against
// a real himmd, which publishes once a second what each of its parts is doing.

#include <gtest/gtest.h>
#include <unistd.h>

#include <map>
#include <string>

#include "../unit/test_util.h"
#include "harness.h"
#include "ros2/diagnostic_msgsPubSubTypes.h"
#include "topic_reader.h"

namespace himm::testing {
namespace diagnostics_test {
namespace {

using Array = diagnostic_msgs::msg::DiagnosticArray;
using Reader = TopicReader<Array, diagnostic_msgs::msg::DiagnosticArrayPubSubType>;

struct Part {
  uint8_t level = 255;
  std::string message;
  std::string hardware_id;
  std::map<std::string, std::string> values;
};

// name -> part, of one array.
std::map<std::string, Part> Parts(const Array& a) {
  std::map<std::string, Part> out;
  for (const auto& s : a.status()) {
    Part& p = out[s.name()];
    p.level = s.level();
    p.message = s.message();
    p.hardware_id = s.hardware_id();
    for (const auto& kv : s.values()) p.values[kv.key()] = kv.value();
  }
  return out;
}

int64_t StampNs(const Array& a) {
  return int64_t{a.header().stamp().sec()} * 1'000'000'000 + a.header().stamp().nanosec();
}

TEST(DiagnosticsTest, HimmdReportsEachPartOnceASecondAndTheFiguresFollowTheStore) {
  TempDir tmp;
  const wire::DdsOptions dds = IsolatedDds();
  Himmd server(tmp.file("himm.db"), dds);
  server.Start();
  auto client = ConnectClient(dds);
  ASSERT_TRUE(client);
  Reader reader(dds, "rt/diagnostics", wire::ServiceReaderQos(10));
  auto arrays = reader.WaitFor(2, 10000);
  ASSERT_GE(arrays.size(), 2u) << server.Log();
  const int64_t gap_ns = StampNs(arrays[1]) - StampNs(arrays[0]);
  EXPECT_GT(gap_ns, 500'000'000);
  EXPECT_LT(gap_ns, 3'000'000'000);

  char host[256] = {};
  gethostname(host, sizeof host - 1);
  auto parts = Parts(arrays[1]);
  for (const char* name :
       {"himmd: store", "himmd: queues", "himmd: mapper", "himmd: region proposals", "himmd: index",
        "himmd: reasoner", "himmd: embedder himm-text-v1", "himmd: embedder himm-image-v1"}) {
    ASSERT_TRUE(parts.contains(name)) << name;
    EXPECT_EQ(parts[name].level, 0) << name << ": " << parts[name].message;
    EXPECT_EQ(parts[name].hardware_id, host);
  }
  EXPECT_EQ(parts["himmd: store"].values["episodes"], "0");
  EXPECT_EQ(parts["himmd: store"].values["schema version"], "10");
  EXPECT_EQ(parts["himmd: embedder himm-text-v1"].values["provider"], "builtin");
  EXPECT_EQ(parts["himmd: reasoner"].values["backend"], "builtin");
  EXPECT_TRUE(parts["himmd: queues"].values.contains("requests"));
  EXPECT_TRUE(parts["himmd: queues"].values.contains("store_writes"));

  // Three steps stored: the next arrays count them.
  ASSERT_TRUE(client->BeginEpisode(SampleEpisode("diag-1")).ok());
  for (uint32_t step = 0; step < 3; ++step) {
    ASSERT_TRUE(client->Ingest(SampleObservation("diag-1", step)).ok());
  }
  bool counted = false;
  for (size_t n = arrays.size() + 1; n < arrays.size() + 6 && !counted; ++n) {
    const auto later = reader.WaitFor(n, 3000);
    ASSERT_GE(later.size(), n);
    auto now = Parts(later.back());
    counted = now["himmd: store"].values["observations"] == "3" &&
              now["himmd: store"].values["open episodes"] == "1";
  }
  EXPECT_TRUE(counted) << "the store's figures never showed the three observations";
}

// A remote reasoner that cannot be reached: each failed decision is answered by the built-in
// reasoner (fallback), and the reasoner's status says so — WARN after one failure, ERROR
// after three in a row, with the error a person can act on.
TEST(DiagnosticsTest, AnUnreachableRemoteReasonerIsAWarningThenAnError) {
  TempDir tmp;
  const wire::DdsOptions dds = IsolatedDds();
  Himmd server(
      tmp.file("himm.db"), dds,
      {"--set", "reasoner.decompose=remote", "--set", "reasoner.base_url=http://127.0.0.1:9/v1",
       "--set", "reasoner.max_attempts=1", "--set", "reasoner.timeout_ms=500"});
  server.Start();
  auto client = ConnectClient(dds);
  ASSERT_TRUE(client);
  Reader reader(dds, "rt/diagnostics", wire::ServiceReaderQos(10));

  auto reasoner_after = [&](size_t arrays_seen) {
    const auto arrays = reader.WaitFor(arrays_seen, 5000);
    EXPECT_GE(arrays.size(), arrays_seen);
    return arrays.empty() ? Part() : Parts(arrays.back())["himmd: reasoner"];
  };
  size_t seen = reader.WaitFor(1, 10000).size();
  ASSERT_GE(seen, 1u);
  Part before = reasoner_after(seen);
  EXPECT_EQ(before.level, 0) << before.message;
  EXPECT_EQ(before.values["route decompose"], "remote");
  EXPECT_EQ(before.values["calls"], "0");

  ASSERT_TRUE(client->Decompose("find the red mug on the table").ok()) << "the fallback answers";
  seen = reader.WaitFor(seen + 2, 5000).size();  // one array after the call, at least
  Part warned = reasoner_after(seen);
  EXPECT_EQ(warned.level, 1) << warned.message;
  EXPECT_NE(warned.message.find("the last call failed"), std::string::npos) << warned.message;
  EXPECT_EQ(warned.values["fallbacks"], "1");

  ASSERT_TRUE(client->Decompose("find the blue chair").ok());
  ASSERT_TRUE(client->Decompose("where is the sofa").ok());
  seen = reader.WaitFor(seen + 2, 5000).size();
  Part failing = reasoner_after(seen);
  EXPECT_EQ(failing.level, 2) << failing.message;
  EXPECT_NE(failing.message.find("the last 3 calls failed"), std::string::npos) << failing.message;
  EXPECT_EQ(failing.values["failed in a row"], "3");
  EXPECT_EQ(failing.values["calls"], "3");
}

}  // namespace
}  // namespace diagnostics_test
}  // namespace himm::testing
