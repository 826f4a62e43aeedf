// The built-in reasoner: each decision an explicit rule (reasoner.h lists the thresholds;
// docs/episodic.md explains them).

#include <cmath>
#include <limits>
#include <sstream>

#include "himm/common/text.h"
#include "himm/server/decomposition.h"
#include "himm/server/reasoner.h"

namespace himm::server {

double DistanceToPoses(const Eigen::Vector2d& point, const std::vector<Pose>& poses) {
  double best = std::numeric_limits<double>::infinity();
  for (const Pose& p : poses) best = std::min(best, (p.position.head<2>() - point).norm());
  return best;
}

namespace {

// Share of the cells within `radius` of `point` that `map` has explored.
double ExploredShare(const OccupancyMap& map, const Eigen::Vector2d& point, double radius) {
  const double step = map.options().cell_size;
  size_t seen = 0, total = 0;
  for (double dx = -radius; dx <= radius + 1e-9; dx += step) {
    for (double dy = -radius; dy <= radius + 1e-9; dy += step) {
      if (dx * dx + dy * dy > radius * radius) continue;
      ++total;
      seen += map.Explored(point + Eigen::Vector2d(dx, dy)) ? 1 : 0;
    }
  }
  return total == 0 ? 0.0 : static_cast<double>(seen) / static_cast<double>(total);
}

class BuiltinReasoner final : public Reasoner {
 public:
  explicit BuiltinReasoner(BuiltinReasonerOptions o) : o_(std::move(o)) {}

  std::string_view name() const override { return "builtin"; }
  bool SeesImages(std::string_view) const override { return false; }

  Result<Decomposition> Decompose(const std::string& instruction) override {
    return DecomposeInstruction(instruction);
  }

  // Same place: similar enough images from cameras close enough together.
  Result<PlaceVerdict> VerifyPlace(const View& current, const View& recalled,
                                   float similarity) override {
    PlaceVerdict v;
    const bool similar = similarity >= o_.verify_min_similarity;
    v.reason = "similarity " + Fixed(similarity) + (similar ? " >= " : " < ") +
               Fixed(o_.verify_min_similarity);
    if (!current.pose_known || !recalled.pose_known) {
      // Without both poses only the images can say it.
      v.same_place = similar;
      v.reason += ", no pose to compare";
      return v;
    }
    const double d = (current.pose.position.head<2>() - recalled.pose.position.head<2>()).norm();
    const bool near = d <= o_.verify_max_distance;
    v.same_place = similar && near;
    v.reason += ", cameras " + Fixed(d) + " m apart" + (near ? " <= " : " > ") +
                Fixed(o_.verify_max_distance) + " m";
    return v;
  }

  // No exploration when the recalled episode shows the target itself, similar enough, with a
  // 3D box to go to, and an instance seen in enough views. Evidence memory no longer trusts
  // (the target seen absent since, another instance) is never gone to; the reason says what
  // memory knows of it.
  Result<ExploreDecision> DecideExplore(const ExploreInput& in) override {
    ExploreDecision d;
    const std::string stale = in.stale.empty()
                                  ? ""
                                  : "; the " + in.stale.front().query + " seen at step " +
                                        std::to_string(in.stale.front().region.step) +
                                        " of episode " + in.stale.front().region.episode_id +
                                        " is no longer there: " + in.stale.front().stale_reason;
    if (in.recalled_episode_id.empty()) {
      d.reason = "no episode of this environment was recalled" + stale;
      return d;
    }
    std::string doubtful;
    for (const Evidence& e : in.evidence) {
      if (e.tier != EvidenceTier::kTarget || !e.region.box_3d) continue;
      if (e.object && e.object->instance.sightings < o_.explore_min_sightings) {
        if (doubtful.empty()) {
          doubtful = "; the " + e.query + " seen at step " + std::to_string(e.region.step) +
                     " was seen in " + std::to_string(e.object->instance.sightings) +
                     " view(s), fewer than " + std::to_string(o_.explore_min_sightings);
        }
        continue;
      }
      if (e.similarity >= o_.explore_min_similarity) {
        d.explore = false;
        d.reason = "episode " + e.region.episode_id + " saw the " + e.query + " ('" +
                   e.region.label + "', similarity " + Fixed(e.similarity) + ") at step " +
                   std::to_string(e.region.step);
        return d;
      }
    }
    d.reason = "episode " + in.recalled_episode_id + " holds no view of the " +
               (in.decomposition.target_object.empty() ? std::string("target")
                                                       : in.decomposition.target_object) +
               " with similarity >= " + Fixed(o_.explore_min_similarity) + doubtful + stale;
    return d;
  }

  Result<Workflow> WritePseudocode(const ExtractionInput&) override { return AgentWorkflow(); }

  Result<std::vector<RuleDraft>> ExtractRules(const ExtractionInput& in) override {
    return BuiltinExtractRules(in);
  }

  Result<FrontierChoice> ChooseFrontiers(const FrontierInput& in) override {
    FrontierChoice c;
    std::ostringstream why;
    if (in.explore) {
      // rho(f) = 1: the recalled map has not explored what lies around the frontier either.
      for (const Frontier& f : in.frontiers) {
        const double share =
            in.recalled == nullptr ? 0.0 : ExploredShare(*in.recalled, f.point, o_.frontier_radius);
        if (share < o_.explored_share) {
          c.keep.push_back(f.id);
        } else {
          why << "frontier " << f.id << " leads where the recalled episode already looked ("
              << Fixed(share * 100, 0) << "% explored); ";
        }
      }
      if (c.keep.empty() && !in.frontiers.empty()) {
        // Never leave the robot with nowhere to go: memory may be stale.
        for (const Frontier& f : in.frontiers) c.keep.push_back(f.id);
        why << "every frontier leads into recalled space; keeping all";
      }
      c.reason =
          "I_explore = 1: keep frontiers leading to space unexplored in both maps. " + why.str();
      return c;
    }
    const bool beyond = o_.frontier_rule != "within";
    for (const Frontier& f : in.frontiers) {
      const double d = DistanceToPoses(f.point, in.recalled_poses);
      if (beyond ? d > o_.d_min : d <= o_.d_min) c.keep.push_back(f.id);
    }
    c.reason = std::string("I_explore = 0: keep frontiers with d(f, T^r) ") +
               (beyond ? "> " : "<= ") + Fixed(o_.d_min) + " m of " +
               std::to_string(in.recalled_poses.size()) + " recalled poses";
    return c;
  }

 private:
  const BuiltinReasonerOptions o_;
};

}  // namespace

std::unique_ptr<Reasoner> MakeBuiltinReasoner(BuiltinReasonerOptions options) {
  return std::make_unique<BuiltinReasoner>(std::move(options));
}

Result<Decomposition> DecomposeWith(Reasoner* reasoner, const std::string& text,
                                    const ValidationLimits& limits) {
  HIMM_RETURN_IF_ERROR(ValidateQueryText(text, limits));
  if (reasoner != nullptr) return reasoner->Decompose(text);
  return DecomposeInstruction(text);
}

}  // namespace himm::server
