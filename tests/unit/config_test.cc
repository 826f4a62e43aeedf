#include "himm/server/config.h"

#include <gtest/gtest.h>

namespace himm::server {
namespace config_test {
namespace {

TEST(ConfigTest, DefaultsAreTheDocumentedOnes) {
  ServerConfig c;
  EXPECT_EQ(c.store.backend, "sqlite");
  EXPECT_EQ(c.store.path, "himm.db");
  EXPECT_EQ(c.store.postgresql, "");
  EXPECT_EQ(c.store.synchronous, "full");
  EXPECT_EQ(c.workers.threads, 4u);
  EXPECT_EQ(c.workers.queue_capacity, 256u);
  EXPECT_EQ(c.limits.max_observation_bytes, 16u << 20);
  EXPECT_EQ(c.dds.shm_segment_bytes, 16u << 20);
}

TEST(ConfigTest, ParsesYamlOverDefaults) {
  auto c = ParseConfig(R"(
store:
  path: /var/lib/himm/fleet.db
  synchronous: normal
dds:
  domain: 42
  initial_peers: [127.0.0.1]
workers:
  threads: 2
embedding_spaces:
  - {name: siglip, dimension: 768}
)");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->store.path, "/var/lib/himm/fleet.db");
  EXPECT_EQ(c->store.synchronous, "normal");
  EXPECT_EQ(c->dds.domain, 42);
  EXPECT_EQ(c->dds.initial_peers, std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(c->workers.threads, 2u);
  EXPECT_EQ(c->workers.queue_capacity, 256u);  // untouched default
  ASSERT_EQ(c->embedding_spaces.size(), 1u);
  EXPECT_EQ(c->embedding_spaces[0].dimension, 768u);
}

TEST(ConfigTest, ThePostgresqlBackendTakesAConnectionString) {
  auto c = ParseConfig(
      "store:\n  backend: postgresql\n  postgresql: host=db1,db2 dbname=himm "
      "target_session_attrs=read-write\n");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->store.backend, "postgresql");
  EXPECT_EQ(c->store.postgresql, "host=db1,db2 dbname=himm target_session_attrs=read-write");
  auto other = ParseConfig("store:\n  backend: mysql\n");
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.status().message().find("store.backend"), std::string::npos);
}

TEST(ConfigTest, RejectsUnknownKeysAndBadValues) {
  auto typo = ParseConfig("store:\n  pth: x.db\n");
  ASSERT_FALSE(typo.ok());
  EXPECT_NE(typo.status().message().find("store.pth"), std::string::npos);
  EXPECT_FALSE(ParseConfig("nonsense: 1\n").ok());
  auto wrong_type = ParseConfig("workers:\n  threads: many\n");
  ASSERT_FALSE(wrong_type.ok());
  EXPECT_NE(wrong_type.status().message().find("workers.threads"), std::string::npos);
  EXPECT_FALSE(ParseConfig("store:\n  synchronous: sometimes\n").ok());
  EXPECT_FALSE(ParseConfig("workers:\n  threads: 0\n").ok());
  EXPECT_FALSE(ParseConfig("{{{").ok());
}

TEST(ConfigTest, MemorySectionsParseAndCheckTheirValues) {
  auto c = ParseConfig(
      "index: {kind: hnsw, hnsw_ef_search: 128, int8_spaces: [himm-image-v1]}\n"
      "episodic: {d_min: 2.0, frontier_rule: within}\n"
      "reasoner: {verify_place: remote, model: gpt-4o, on_remote_failure: fail}\n"
      "semantic: {region_label_space: minilm-l6-v2}\n");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->index.kind, "hnsw");
  EXPECT_EQ(c->index.hnsw_ef_search, 128u);
  EXPECT_EQ(c->index.int8_spaces, std::vector<std::string>{"himm-image-v1"});
  EXPECT_EQ(c->index.int8_candidates, 4u);
  EXPECT_DOUBLE_EQ(c->episodic.d_min, 2.0);
  EXPECT_EQ(c->episodic.frontier_rule, "within");
  EXPECT_EQ(c->reasoner.verify_place, "remote");
  EXPECT_EQ(c->reasoner.decompose, "builtin");
  EXPECT_EQ(c->chat.model, "gpt-4o");
  EXPECT_EQ(c->semantic.region_label_space, "minilm-l6-v2");
  for (const char* bad :
       {"index: {kind: faiss}\n", "index: {int8_spaces: [no-such-space]}\n",
        "index: {int8_candidates: 0}\n", "episodic: {frontier_rule: sideways}\n",
        "episodic: {d_min: -1}\n", "reasoner: {decompose: oracle}\n",
        "reasoner: {on_remote_failure: retry}\n", "reasoner: {max_concurrency: 0}\n",
        "embedding_endpoints: [{name: builtin, base_url: x}]\n"}) {
    EXPECT_FALSE(ParseConfig(bad).ok()) << bad;
  }
}

TEST(ConfigTest, OverridesAndDumpRoundTrip) {
  ServerConfig c;
  ASSERT_TRUE(ApplyOverride(c, "limits.max_regions=12").ok());
  ASSERT_TRUE(ApplyOverride(c, "dds.partition=site-a").ok());
  EXPECT_EQ(c.limits.max_regions, 12u);
  EXPECT_EQ(c.dds.partition, "site-a");
  EXPECT_FALSE(ApplyOverride(c, "nosuchsection=1").ok());
  ASSERT_TRUE(ApplyOverride(c, "embedding_spaces=[{name: s, dimension: 3}]").ok());
  EXPECT_EQ(c.embedding_spaces.size(), 1u);
  EXPECT_FALSE(ApplyOverride(c, "limits.max_regions").ok());
  auto again = ParseConfig(ToYaml(c));
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(again->limits.max_regions, 12u);
  EXPECT_EQ(again->dds.partition, "site-a");
  EXPECT_EQ(again->embedding_spaces.size(), c.embedding_spaces.size());
}

}  // namespace
}  // namespace config_test
}  // namespace himm::server
