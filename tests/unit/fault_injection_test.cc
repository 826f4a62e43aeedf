// The store under a failing disk, through a fault-injecting SQLite VFS: writes and fsyncs
// that fail from a random point on, a disk that fills up, a medium that turns read-only.
// Each fault must reach the caller as a clear error, and after the fault is gone a fresh,
// fault-free open must find every write that was acknowledged, an intact database, and
// nothing half-written. A full disk must still let episodes be deleted.

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <functional>
#include <map>
#include <random>

#include "fault_vfs.h"
#include "himm/server/store.h"
#include "test_util.h"

namespace himm::server {
namespace fault_injection_test {
namespace {

using testing::FaultVfs;
using testing::SampleEpisode;
using testing::SampleObservation;

class FaultInjectionTest : public ::testing::Test {
 public:
  std::unique_ptr<Store> Open(const std::string& vfs, uint64_t reserve = 1u << 20) {
    StoreOptions o;
    o.path = tmp_.file("himm.db");
    o.vfs = vfs;
    o.reserve_bytes = reserve;
    auto s = Store::Open(o);
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    return s.ok() ? std::move(s).value() : nullptr;
  }

  // Ingests steps [from, to) of `episode`; remembers the acknowledged ones and returns the
  // errors of the rest.
  std::vector<Status> Ingest(Store& store, const std::string& episode, uint32_t from, uint32_t to) {
    std::vector<Status> errors;
    for (uint32_t s = from; s < to; ++s) {
      auto r = store.episodes().PutObservation(SampleObservation(episode, s));
      if (r.ok()) {
        acked_[episode].push_back(s);
      } else {
        errors.push_back(r.status());
      }
    }
    return errors;
  }

  // A fault-free open finds every acknowledged step and a sound database.
  void ExpectAcknowledgedIntact() {
    auto store = Open("");
    ASSERT_TRUE(store);
    auto integrity = store->IntegrityCheck();
    ASSERT_TRUE(integrity.ok());
    EXPECT_EQ(*integrity, "ok");
    for (const auto& [episode, steps] : acked_) {
      for (uint32_t s : steps) {
        auto o = store->episodes().GetObservation(episode, s, /*include_images=*/true, false);
        ASSERT_TRUE(o.ok()) << episode << " step " << s
                            << " was acknowledged: " << o.status().ToString();
        EXPECT_EQ(o->observation.rgb.data, SampleObservation(episode, s).rgb.data);
      }
      auto e = store->episodes().GetEpisode(episode);
      ASSERT_TRUE(e.ok());
      EXPECT_GE(e->observation_count, steps.size());
    }
  }

  testing::TempDir tmp_;
  std::map<std::string, std::vector<uint32_t>> acked_;
};

// Five rounds: 5 steps stored, `arm` sets the fault at a random point, 20 more steps sent
// (each refused one checked by `check`), the fault cleared, 3 more steps that must go in;
// then a fault-free open must find every acknowledged step.
void FaultRounds(FaultInjectionTest& t, const std::string& name, uint32_t seed,
                 const std::function<void(FaultVfs&, std::mt19937&)>& arm,
                 const std::function<void(const Status&)>& check) {
  std::mt19937 rng(seed);
  for (int round = 0; round < 5; ++round) {
    FaultVfs vfs(name);
    {
      auto store = t.Open(vfs.name());
      ASSERT_TRUE(store);
      const std::string ep = name + "-" + std::to_string(round);
      ASSERT_TRUE(store->episodes().BeginEpisode(SampleEpisode(ep)).ok());
      ASSERT_TRUE(t.Ingest(*store, ep, 0, 5).empty());
      arm(vfs, rng);
      const auto errors = t.Ingest(*store, ep, 5, 25);
      ASSERT_FALSE(errors.empty()) << "the fault never fired";
      for (const Status& e : errors) check(e);
      vfs.ClearFaults();
      // The store serves again once the disk does.
      EXPECT_TRUE(t.Ingest(*store, ep, 25, 28).empty());
    }
    t.ExpectAcknowledgedIntact();
  }
}

TEST_F(FaultInjectionTest, FailingWritesGiveClearErrorsAndLoseNothingAcknowledged) {
  FaultRounds(
      *this, "fault-write", 3,
      [](FaultVfs& vfs, std::mt19937& rng) { vfs.FailWritesAfter(rng() % 20, SQLITE_IOERR_WRITE); },
      [](const Status& e) {
        EXPECT_EQ(e.code(), Code::kInternal) << e.ToString();
        EXPECT_NE(e.message().find("disk I/O error"), std::string::npos) << e.message();
      });
}

TEST_F(FaultInjectionTest, FailingFsyncIsNeverAcknowledged) {
  FaultRounds(
      *this, "fault-sync", 4,
      [](FaultVfs& vfs, std::mt19937& rng) { vfs.FailSyncsAfter(rng() % 6); },
      [](const Status& e) {
        EXPECT_EQ(e.code(), Code::kInternal) << e.ToString();
        EXPECT_NE(e.message().find("disk I/O error"), std::string::npos) << e.message();
      });
}

TEST_F(FaultInjectionTest, AFullDiskRefusesWritesButStillDeletes) {
  FaultVfs vfs("himm-fault-full");
  {
    auto store = Open(vfs.name(), /*reserve=*/1u << 20);
    ASSERT_TRUE(store);
    for (const char* ep : {"ep-old", "ep-new"})
      ASSERT_TRUE(store->episodes().BeginEpisode(SampleEpisode(ep)).ok());
    ASSERT_TRUE(Ingest(*store, "ep-old", 0, 40).empty());
    // The disk is full from here on: nothing more fits.
    vfs.SetQuota(vfs.used_bytes());
    const auto refused = Ingest(*store, "ep-new", 0, 10);
    ASSERT_EQ(refused.size(), 10u);
    for (const Status& e : refused) {
      EXPECT_EQ(e.code(), Code::kResourceExhausted) << e.ToString();
      EXPECT_NE(e.message().find("full"), std::string::npos) << e.message();
    }
    // Deleting wins space back: the reserve gives the delete room to commit.
    auto deleted = store->episodes().DeleteEpisode("ep-old");
    ASSERT_TRUE(deleted.ok()) << deleted.status().ToString();
    EXPECT_EQ(*deleted, 40u);
    acked_.erase("ep-old");
    // The freed pages take new observations without the disk growing.
    EXPECT_TRUE(Ingest(*store, "ep-new", 0, 10).empty());
  }
  vfs.ClearFaults();
  ExpectAcknowledgedIntact();
  auto store = Open("");
  ASSERT_TRUE(store);
  EXPECT_TRUE(store->episodes().GetEpisode("ep-old").status().IsNotFound());
}

TEST_F(FaultInjectionTest, AMediumTurnedReadOnlyRefusesWritesAndKeepsServingReads) {
  FaultVfs vfs("himm-fault-ro");
  {
    auto store = Open(vfs.name());
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->episodes().BeginEpisode(SampleEpisode("ep-ro")).ok());
    ASSERT_TRUE(Ingest(*store, "ep-ro", 0, 5).empty());
    vfs.FailWritesAfter(0, SQLITE_READONLY);
    const auto errors = Ingest(*store, "ep-ro", 5, 8);
    ASSERT_EQ(errors.size(), 3u);
    for (const Status& e : errors) {
      EXPECT_NE(e.message().find("readonly"), std::string::npos) << e.ToString();
    }
    EXPECT_TRUE(store->episodes().DeleteEpisode("ep-ro").status().code() != Code::kOk);
    auto read = store->episodes().GetObservation("ep-ro", 4, true, false);
    EXPECT_TRUE(read.ok()) << read.status().ToString();
    vfs.ClearFaults();
  }
  ExpectAcknowledgedIntact();
}

}  // namespace
}  // namespace fault_injection_test
}  // namespace himm::server
