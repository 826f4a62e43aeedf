#include "himm/sim/tasks.h"

#include "himm/common/metrics.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <map>

namespace himm::sim {
namespace {

std::string RoomName(const House& h, const Object& o) {
  return std::string(ToString(h.rooms[static_cast<size_t>(o.room)].type));
}

std::string Trimmed(const std::string& s) {
  std::string out;
  for (char c : s) out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  while (!out.empty() &&
         (std::isspace(static_cast<unsigned char>(out.back())) || out.back() == '.')) {
    out.pop_back();
  }
  size_t start = 0;
  while (start < out.size() && std::isspace(static_cast<unsigned char>(out[start]))) ++start;
  return out.substr(start);
}

template <typename T>
const T& Pick(const std::vector<T>& v, std::mt19937_64& rng) {
  return v[std::uniform_int_distribution<size_t>(0, v.size() - 1)(rng)];
}

}  // namespace

std::vector<SimTask> MakeGoatTasks(const House& h, std::mt19937_64& rng, int subtasks) {
  std::map<std::string, std::vector<std::string>> by_category;
  std::map<std::string, std::vector<const Object*>> by_description;
  for (const Object& o : h.objects) {
    by_category[o.category].push_back(o.id);
    by_description[o.colour + " " + o.category + " in the " + RoomName(h, o)].push_back(&o);
  }
  std::vector<std::string> categories, descriptions;
  for (const auto& [c, ids] : by_category) categories.push_back(c);
  for (const auto& [d, objs] : by_description) {
    if (objs.size() == 1) descriptions.push_back(d);
  }
  std::vector<SimTask> out;
  std::vector<std::string> used;
  for (int n = 0; n < subtasks * 4 && static_cast<int>(out.size()) < subtasks; ++n) {
    SimTask t;
    t.kind = TaskKind::kGoat;
    if (std::uniform_real_distribution<double>(0, 1)(rng) < 0.5 && !descriptions.empty()) {
      const std::string& d = Pick(descriptions, rng);
      const Object* o = by_description[d].front();
      t.instruction = "Find the " + d + ".";
      t.category = "goat description";
      t.target_ids = {o->id};
      t.answer = o->category;
    } else if (!categories.empty()) {
      const std::string& c = Pick(categories, rng);
      t.instruction = "Find a " + c + ".";
      t.category = "goat object";
      t.target_ids = by_category[c];
      t.answer = c;
    } else {
      break;
    }
    // One category per chain: the next target is never the one the robot stands at.
    if (std::find(used.begin(), used.end(), t.answer) != used.end()) continue;
    used.push_back(t.answer);
    out.push_back(std::move(t));
  }
  return out;
}

SimTask MakeEqaTask(const House& h, std::mt19937_64& rng) {
  std::map<std::string, std::vector<const Object*>> by_category, by_category_room;
  for (const Object& o : h.objects) {
    by_category[o.category].push_back(&o);
    by_category_room[o.category + "|" + RoomName(h, o)].push_back(&o);
  }
  std::vector<const Object*> unique_in_room, unique_in_house;
  for (const auto& [k, objs] : by_category_room) {
    if (objs.size() == 1) unique_in_room.push_back(objs.front());
  }
  for (const auto& [k, objs] : by_category) {
    if (objs.size() == 1) unique_in_house.push_back(objs.front());
  }
  SimTask t;
  t.kind = TaskKind::kEqa;
  const bool colour =
      unique_in_house.empty() ||
      (!unique_in_room.empty() && std::uniform_real_distribution<double>(0, 1)(rng) < 0.5);
  if (colour) {
    const Object* o = Pick(unique_in_room, rng);
    t.instruction = "What colour is the " + o->category + " in the " + RoomName(h, *o) + "?";
    t.category = "attribute recognition";
    t.answer = o->colour;
    t.target_ids = {o->id};
  } else {
    const Object* o = Pick(unique_in_house, rng);
    t.instruction = "In which room is the " + o->category + "?";
    t.category = "object localization";
    t.answer = RoomName(h, *o);
    t.target_ids = {o->id};
  }
  return t;
}

std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> TargetBoxes(const House& h,
                                                                     const SimTask& task) {
  return TargetBoxes(h.objects, task);
}

std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> TargetBoxes(
    const std::vector<Object>& objects, const SimTask& task) {
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> out;
  for (const Object& o : objects) {
    if (std::find(task.target_ids.begin(), task.target_ids.end(), o.id) != task.target_ids.end()) {
      out.emplace_back(o.min.head<2>(), o.max.head<2>());
    }
  }
  return out;
}

Eigen::Vector2d RandomStart(const House& h, std::mt19937_64& rng) {
  // Reachable: as far from walls as a room's free floor allows, checked against the
  // connectivity the generator guarantees (every free cell of a room's interior).
  for (;;) {
    const Room& r = Pick(h.rooms, rng);
    // Two draws as one call's arguments come in the order each compiler picks (gcc y first,
    // clang x first), and the same seed would start robots elsewhere: y is drawn first, as
    // every figure in docs/results.md was made.
    const double y = std::uniform_real_distribution<double>(r.min.y() + 0.4, r.max.y() - 0.4)(rng);
    const double x = std::uniform_real_distribution<double>(r.min.x() + 0.4, r.max.x() - 0.4)(rng);
    const Eigen::Vector2d p(x, y);
    if (h.Free(p)) return p;
  }
}

bool SameAnswer(const std::string& a, const std::string& b) { return Trimmed(a) == Trimmed(b); }

TaskScore Score(const House& h, const SimTask& task, double shortest, double path,
                const Eigen::Vector2d& stop, bool stopped, const std::string& answer) {
  TaskScore s;
  s.shortest = shortest;
  s.path = path;
  s.final_distance = std::numeric_limits<double>::infinity();
  for (const auto& [lo, hi] : TargetBoxes(h, task)) {
    s.final_distance = std::min(s.final_distance, FootprintDistance(lo, hi, stop));
  }
  const double efficiency = PathEfficiency(shortest, path);
  if (task.kind == TaskKind::kEqa) {
    s.answered = !answer.empty();
    s.correct = s.answered && SameAnswer(answer, task.answer);
    s.success = s.correct;
    s.spl = s.answered ? efficiency : 0.0;
    s.answer_spl = s.correct ? s.spl : 0.0;
  } else {
    s.success = stopped && s.final_distance <= kSuccessDistance;
    s.spl = s.success ? efficiency : 0.0;
  }
  return s;
}

}  // namespace himm::sim
