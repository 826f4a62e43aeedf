// Episode's field list (HIMM_EPISODE_FIELDS) is the one place its fields are written for the
// wire, the JSON and the digest: every member is on the list, and changing any one field of
// the list reaches exactly the forms the list gives it. A field added to Episode and to the
// list is checked here with no test of its own.

#include <gtest/gtest.h>

#include <set>
#include <type_traits>

#include "himm/common/digest.h"
#include "himm/common/episode_format.h"
#include "himm/common/field_count.h"
#include "himm/common/json_codec.h"
#include "himm/wire/convert.h"
#include "test_util.h"

namespace himm {
namespace episode_fields_test {
namespace {

#define HIMM_COUNT_FIELD(member, json, forms) +1
constexpr size_t kListed = 0 HIMM_EPISODE_FIELDS(HIMM_COUNT_FIELD);
constexpr size_t kOutcomeListed = 0 HIMM_OUTCOME_FIELDS(HIMM_COUNT_FIELD);
#undef HIMM_COUNT_FIELD
static_assert(MemberCount<Episode>() == kListed,
              "an Episode member is missing from HIMM_EPISODE_FIELDS (common/include/himm/"
              "common/types.h): add it there, with its JSON place and its forms");
static_assert(MemberCount<Outcome>() == kOutcomeListed,
              "an Outcome member is missing from HIMM_OUTCOME_FIELDS (common/include/himm/"
              "common/types.h)");

// A value of the field's type other than `v`, still valid where ids are checked.
std::string Other(const std::string& v) { return v + "x"; }
Success Other(Success v) { return v == Success::kYes ? Success::kNo : Success::kYes; }
bool Other(bool v) { return !v; }
TaskKind Other(TaskKind v) { return v == TaskKind::kGoat ? TaskKind::kEqa : TaskKind::kGoat; }
Split Other(Split v) { return v == Split::kTest ? Split::kTrain : Split::kTest; }
Outcome Other(const Outcome& v) {
  Outcome o = v;
  o.answer += " in the hall";
  return o;
}
std::vector<Eigen::Vector3d> Other(std::vector<Eigen::Vector3d> v) {
  v.push_back({4.5, -1.25, 0});
  return v;
}
template <class T>
T Other(T v) {
  static_assert(std::is_arithmetic_v<T>, "give the new field's type an Other()");
  return v + 7;
}

// The struct with its i-th listed field changed; its name and forms.
template <class S>
struct Changed {
  S episode;
  std::string name;
  unsigned forms = 0;
};
template <class S>
Changed<S> ChangeField(const S& base, size_t i) {
  Changed<S> c{base, "", 0};
  size_t k = 0;
  VisitFields(c.episode, [&](const char* name, const char*, auto forms, auto& value) {
    if (k++ != i) return;
    value = Other(value);
    c.name = name;
    c.forms = decltype(forms)::value;
  });
  return c;
}

// What the recorded-episode format writes and reads back of `e`.
Episode ThroughTheFile(const Episode& e, const std::filesystem::path& dir) {
  auto w = EpisodeWriter::Create(dir, e);
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_TRUE((*w)->Finish().ok());
  auto r = EpisodeReader::Open(dir);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? (*r)->episode() : Episode{};
}

Episode ThroughTheWire(const Episode& e) {
  himm_msgs::msg::Episode m;
  wire::ToWire(e, &m);
  auto back = wire::FromWire(m);
  EXPECT_TRUE(back.ok()) << back.status().ToString();
  return back.ok() ? *back : Episode{};
}

// Only the fields of `forms`; the others at their defaults.
template <class S>
S OnlyForm(const S& e, unsigned form) {
  S out;
  size_t k = 0;
  VisitFields(out, [&](const char*, const char*, auto forms, auto& value) {
    const bool wanted = (decltype(forms)::value & form) != 0;
    size_t j = 0;
    VisitFields(e, [&](const char*, const char*, auto, const auto& from) {
      if constexpr (std::is_same_v<std::decay_t<decltype(from)>, std::decay_t<decltype(value)>>) {
        if (j == k && wanted) value = from;
      }
      ++j;
    });
    ++k;
  });
  return out;
}

TEST(EpisodeFieldsTest, EveryListedFieldReachesExactlyItsForms) {
  testing::TempDir tmp;
  Episode base = testing::SampleEpisode("ep-fields");
  base.end_ns = base.start_ns + 5;
  base.outcome = {Success::kYes, true, "the fridge", 3.5};
  base.observation_count = 4;
  std::set<std::string> names;
  for (size_t i = 0; i < kListed; ++i) {
    const Changed<Episode> c = ChangeField(base, i);
    SCOPED_TRACE(c.name);
    ASSERT_FALSE(c.name.empty());
    EXPECT_TRUE(names.insert(c.name).second) << "listed twice";
    ASSERT_NE(c.episode, base);

    const Episode wire = ThroughTheWire(c.episode);
    EXPECT_EQ(wire, OnlyForm(c.episode, field::kWire));
    EXPECT_EQ(wire != ThroughTheWire(base), (c.forms & field::kWire) != 0);

    const Episode file = ThroughTheFile(c.episode, tmp.path() / std::to_string(i));
    EXPECT_EQ(file, OnlyForm(c.episode, field::kFile));
    EXPECT_EQ(ToJson(c.episode) != ToJson(base), (c.forms & field::kFile) != 0);
    EXPECT_EQ(ToJson(c.episode, field::kView) != ToJson(base, field::kView),
              (c.forms & (field::kView | field::kFile)) != 0);

    EXPECT_EQ(ContentDigest(c.episode) != ContentDigest(base), (c.forms & field::kDigest) != 0);
  }
}

// The outcome's fields the same way: on the wire, in episode.json and himmctl, in the digest.
TEST(EpisodeFieldsTest, EveryListedOutcomeFieldReachesExactlyItsForms) {
  testing::TempDir tmp;
  Episode episode = testing::SampleEpisode("ep-outcome");
  const Outcome base{Success::kNo, false, "in the kitchen", 12.75};
  episode.outcome = base;
  for (size_t i = 0; i < kOutcomeListed; ++i) {
    const Changed<Outcome> c = ChangeField(base, i);
    SCOPED_TRACE(c.name);
    ASSERT_NE(c.episode, base);
    himm_msgs::msg::Outcome m;
    wire::ToWire(c.episode, &m);
    auto wire = wire::FromWire(m);
    ASSERT_TRUE(wire.ok()) << wire.status().ToString();
    EXPECT_EQ(*wire, OnlyForm(c.episode, field::kWire));
    Episode changed = episode;
    changed.outcome = c.episode;
    EXPECT_EQ(ThroughTheFile(changed, tmp.path() / std::to_string(i)).outcome,
              OnlyForm(c.episode, field::kFile));
    EXPECT_EQ(ToJson(c.episode) != ToJson(base), (c.forms & field::kFile) != 0);
    EXPECT_EQ(ContentDigest(c.episode) != ContentDigest(base), (c.forms & field::kDigest) != 0);
  }
  // An unknown success is null in the JSON and reads back unknown.
  EXPECT_TRUE(ToJson(Outcome{}).at("success").is_null());
  EXPECT_EQ(ThroughTheFile(testing::SampleEpisode("ep-unknown"), tmp.path() / "unknown").outcome,
            Outcome{});
}

// The digest is what stored episodes are recognised by when a robot sends one again: the
// field list hashes as the hand-written digest before it did (the values pinned here were
// computed by that code), and a field left out while empty (the category) leaves the
// digests of episodes without one unchanged.
TEST(EpisodeFieldsTest, TheDigestIsTheOneStoredEpisodesWereRecognisedBy) {
  // SampleEpisode's values as they were when the digests below were computed.
  Episode e = testing::SampleEpisode("ep-digest", "env-1", "robot-1");
  EXPECT_EQ(ContentDigest(e), 12552264349827117756ULL);
  e.category = "object localization";
  EXPECT_EQ(ContentDigest(e), 15616093734720454806ULL);
  e.category.clear();
  EXPECT_FALSE(ToJson(e).contains("category"));
  // An EndEpisode sent again is recognised by its outcome's digest, stored with the episode.
  EXPECT_EQ(ContentDigest(Outcome{Success::kNo, true, "in the kitchen", 12.75}),
            5248388622411041345ULL);
  EXPECT_EQ(ContentDigest(Outcome{}), 11003051734741329167ULL);
}

}  // namespace
}  // namespace episode_fields_test
}  // namespace himm
