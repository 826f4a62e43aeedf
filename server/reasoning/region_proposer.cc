#include "himm/server/region_proposer.h"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace himm::server {
namespace {

using nlohmann::json;

json Integer(int64_t minimum, int64_t maximum) {
  return {{"type", "integer"}, {"minimum", minimum}, {"maximum", maximum}};
}

json AnswerSchema() {
  constexpr int64_t kSide = 1 << 16;  // past any image side the edge accepts
  const json box = ObjectSchema({{"x", Integer(0, kSide)},
                                 {"y", Integer(0, kSide)},
                                 {"width", Integer(1, kSide)},
                                 {"height", Integer(1, kSide)}});
  const json region = ObjectSchema(
      {{"label", {{"type", "string"}}}, {"confidence", Integer(0, 100)}, {"box", box}});
  // The count is checked by Read, with a message naming the bound.
  return ObjectSchema({{"regions", {{"type", "array"}, {"items", region}}}});
}

}  // namespace

Result<std::unique_ptr<RegionProposer>> RegionProposer::Make(const ChatEndpoint& chat,
                                                             const RegionProposalOptions& options,
                                                             const ValidationLimits& limits) {
  if (options.propose != "remote") {
    return Status::InvalidArgument("regions.propose is '" + options.propose +
                                   "'; a proposer is made for remote only");
  }
  if (options.queue < 1 || options.queue > 100'000) {
    return Status::InvalidArgument("regions.queue must be 1 to 100000");
  }
  if (options.max_regions < 1 || options.max_regions > 64) {
    return Status::InvalidArgument("regions.max_regions must be 1 to 64");
  }
  HIMM_ASSIGN_OR_RETURN(auto client, ChatClient::Make(chat, {"propose_regions"}));
  std::unique_ptr<RegionProposer> p(new RegionProposer(std::move(client), options, limits));
  const int threads = std::max(1, chat.max_concurrency);
  for (int i = 0; i < threads; ++i) p->threads_.emplace_back([q = p.get()] { q->Work(); });
  return p;
}

RegionProposer::RegionProposer(std::unique_ptr<ChatClient> chat, RegionProposalOptions options,
                               ValidationLimits limits)
    : chat_(std::move(chat)),
      options_(std::move(options)),
      limits_(limits),
      source_("himmd:" + chat_->endpoint().model),
      schema_(AnswerSchema()) {}

RegionProposer::~RegionProposer() { Stop(); }

bool RegionProposer::Offer(ProposalJob job) {
  {
    MutexLock lock(mu_);
    if (!stopping_ && queue_.size() < options_.queue) {
      queue_.push_back(std::move(job));
      cv_.NotifyOne();
      return true;
    }
  }
  // A skipped observation is logged at every power of two, so a flood stays a few lines.
  const uint64_t skipped = ++skipped_;
  if ((skipped & (skipped - 1)) == 0) {
    spdlog::warn(
        "event=regions_skipped skipped_total={} reason=\"{} observations wait for region "
        "proposals (regions.queue)\"",
        skipped, options_.queue);
  }
  return false;
}

void RegionProposer::Stop() {
  {
    MutexLock lock(mu_);
    stopping_ = true;
    queue_.clear();
  }
  cv_.NotifyAll();
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

RegionProposer::Counts RegionProposer::counts() const {
  Counts c;
  c.proposed = proposed_.load();
  c.regions = regions_.load();
  c.empty = empty_.load();
  c.failed = failed_.load();
  c.skipped = skipped_.load();
  MutexLock lock(mu_);
  c.queued = queue_.size();
  c.capacity = options_.queue;
  return c;
}

void RegionProposer::Work() {
  while (true) {
    ProposalJob job;
    {
      MutexLock lock(mu_);
      cv_.Wait(lock, [&]() HIMM_REQUIRES(mu_) { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      job = std::move(queue_.front());
      queue_.pop_front();
    }
    Propose(job);
  }
}

Result<std::vector<Region>> RegionProposer::Read(const json& a, const Intrinsics& k) const {
  HIMM_RETURN_IF_ERROR(CheckSchema(a, schema_));
  const json& list = a["regions"];
  if (list.size() > options_.max_regions) {
    return Status::InvalidArgument("the answer has " + std::to_string(list.size()) +
                                   " regions; at most " + std::to_string(options_.max_regions) +
                                   " were asked for");
  }
  std::vector<Region> out;
  for (size_t i = 0; i < list.size(); ++i) {
    const json& r = list[i];
    const std::string field = "regions[" + std::to_string(i) + "]";
    Region region;
    region.label = r["label"].get<std::string>();
    if (region.label.empty()) return Status::InvalidArgument(field + ".label is empty");
    HIMM_RETURN_IF_ERROR(ValidateText(region.label, field + ".label", limits_));
    region.score = static_cast<float>(r["confidence"].get<int64_t>()) / 100.0f;
    const json& b = r["box"];
    const int64_t x = b["x"].get<int64_t>(), y = b["y"].get<int64_t>();
    const int64_t w = b["width"].get<int64_t>(), h = b["height"].get<int64_t>();
    region.box = {static_cast<float>(x), static_cast<float>(y), static_cast<float>(w),
                  static_cast<float>(h)};
    HIMM_RETURN_IF_ERROR(ValidateRegionBox(region.box, field + ".box", k));
    region.source = source_;
    out.push_back(std::move(region));
  }
  return out;
}

void RegionProposer::Propose(const ProposalJob& job) {
  std::vector<Region> regions;
  auto answer = chat_->Ask("propose_regions",
                           {{"width", std::to_string(job.intrinsics.width)},
                            {"height", std::to_string(job.intrinsics.height)},
                            {"max_regions", std::to_string(options_.max_regions)}},
                           {job.rgb}, schema_, [&](const json& a) {
                             auto read = Read(a, job.intrinsics);
                             if (read.ok()) regions = std::move(*read);
                             return read.status();
                           });
  const size_t n = regions.size();
  Result<std::vector<Region>> result = std::move(regions);
  if (!answer.ok()) {
    spdlog::warn("event=regions_not_proposed episode={} step={} reason=\"{}\"", job.episode_id,
                 job.step, answer.status().ToString());
    result = answer.status();
  }
  const Status stored = sink_ ? sink_(job, std::move(result)) : Status::Internal("no sink");
  if (!answer.ok()) {
    ++failed_;
  } else if (!stored.ok()) {
    ++failed_;
    spdlog::warn("event=regions_not_stored episode={} step={} reason=\"{}\"", job.episode_id,
                 job.step, stored.ToString());
  } else if (n == 0) {
    ++empty_;
  } else {
    ++proposed_;
    regions_ += n;
    spdlog::info("event=regions_proposed episode={} step={} regions={} source={}", job.episode_id,
                 job.step, n, source_);
  }
}

}  // namespace himm::server
