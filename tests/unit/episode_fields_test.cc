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
#undef HIMM_COUNT_FIELD
static_assert(MemberCount<Episode>() == kListed,
              "an Episode member is missing from HIMM_EPISODE_FIELDS (common/include/himm/"
              "common/types.h): add it there, with its JSON place and its forms");

// A value of the field's type other than `v`, still valid where ids are checked.
std::string Other(const std::string& v) { return v + "x"; }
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

// The episode with its i-th listed field changed; its name and forms.
struct Changed {
  Episode episode;
  std::string name;
  unsigned forms = 0;
};
Changed ChangeField(const Episode& base, size_t i) {
  Changed c{base, "", 0};
  size_t k = 0;
  VisitEpisodeFields(c.episode, [&](const char* name, const char*, auto forms, auto& value) {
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
Episode OnlyForm(const Episode& e, unsigned form) {
  Episode out;
  size_t k = 0;
  VisitEpisodeFields(out, [&](const char*, const char*, auto forms, auto& value) {
    size_t j = 0;
    VisitEpisodeFields(e, [&](const char*, const char*, auto, const auto& from) {
      if constexpr (std::is_same_v<std::decay_t<decltype(from)>, std::decay_t<decltype(value)>>) {
        if (j == k && (decltype(forms)::value & form)) value = from;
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
    const Changed c = ChangeField(base, i);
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
}

}  // namespace
}  // namespace episode_fields_test
}  // namespace himm
