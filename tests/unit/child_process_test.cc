// Child processes as tests, benchmarks and the simulated fleet start them: output captured,
// failures to start said, and starting safe while other threads allocate.

#include "himm/common/child_process.h"

#include <gtest/gtest.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "test_util.h"

namespace himm {
namespace child_process_test {
namespace {

TEST(ChildProcessTest, OutputAndExitCodeAreCaptured) {
  const ProcessResult r = himm::Run("/bin/sh", {"-c", "echo out; echo err >&2; exit 7"});
  EXPECT_EQ(r.exit_code, 7);
  EXPECT_EQ(r.out, "out\n");
  EXPECT_EQ(r.err, "err\n");
}

TEST(ChildProcessTest, OneFileTakesBothStreamsAndAppendKeepsWhatWasThere) {
  testing::TempDir tmp;
  const std::string log = tmp.file("log");
  for (int i = 0; i < 2; ++i) {
    ChildProcess p;
    ASSERT_TRUE(p.Start("/bin/sh", {"-c", "echo a; echo b >&2"}, log, log, /*append=*/true));
    EXPECT_EQ(p.Wait(), 0);
  }
  EXPECT_EQ(ReadTextFile(log), "a\nb\na\nb\n");
}

TEST(ChildProcessTest, AProgramThatDoesNotExistIsNotStartedAndSaysWhy) {
  ChildProcess p;
  EXPECT_FALSE(p.Start("/nonexistent/program", {}, "/dev/null", "/dev/null"));
  EXPECT_FALSE(p.running());
  const ProcessResult r = himm::Run("/nonexistent/program", {});
  EXPECT_EQ(r.exit_code, -1);
  EXPECT_NE(r.err.find("could not be started: No such file or directory"), std::string::npos)
      << r.err;
}

TEST(ChildProcessTest, AProgramStillRunningAtItsTimeoutIsKilledAndSaysWhatItWasDoing) {
  const ProcessResult r = himm::Run("/bin/sleep", {"30"}, 200);
  EXPECT_EQ(r.exit_code, -1);
  EXPECT_NE(r.err.find("still running after 200 ms and was killed"), std::string::npos) << r.err;
  // What it was doing: the program it was running then (not the test's own image, which a
  // child that never reached exec would still be), and where its thread waited.
  EXPECT_NE(r.err.find("it was /usr/bin/sleep (pid "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(" sleep in "), std::string::npos) << r.err;
}

// Tests start robots while their other threads (DDS, a second robot's session) allocate: a
// child that allocated between fork and exec could hang on an allocator lock held at the fork
// (POSIX allows a multithreaded program's child only async-signal-safe calls). Every start here
// must run and exit within its timeout.
TEST(ChildProcessTest, ChildrenStartWhileOtherThreadsAllocate) {
  std::atomic<bool> stop{false};
  std::vector<std::thread> churn;
  for (int t = 0; t < 3; ++t) {
    churn.emplace_back([&] {
      while (!stop.load(std::memory_order_relaxed)) {
        // Small blocks (thread caches), and large ones: those take the allocator's global
        // locks.
        std::vector<std::unique_ptr<std::string>> v;
        for (int i = 0; i < 64; ++i) v.push_back(std::make_unique<std::string>(512, 'x'));
        for (int i = 0; i < 4; ++i) v.push_back(std::make_unique<std::string>(1 << 20, 'x'));
      }
    });
  }
  int started = 0;
  for (int i = 0; i < 150; ++i) {
    const ProcessResult r = himm::Run("/bin/true", {}, 20000);
    if (r.exit_code != 0) {
      ADD_FAILURE() << "start " << i << ": exit " << r.exit_code << ": " << r.err;
      break;
    }
    ++started;
  }
  stop = true;
  for (auto& t : churn) t.join();
  EXPECT_EQ(started, 150);
}

}  // namespace
}  // namespace child_process_test
}  // namespace himm
