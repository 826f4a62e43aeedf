// himmctl rules extract | list | show | query | delete | export | import: semantic memory.

#include <cstdio>
#include <fstream>
#include <sstream>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"
#include "progress.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

json RuleJson(const Rule& r) {
  json sources = json::array();
  for (const auto& s : r.sources)
    sources.push_back({{"episode_id", s.episode_id}, {"steps", s.steps}});
  return {{"rule_id", r.rule_id},
          {"key", r.key},
          {"form", ToString(r.form)},
          {"when", r.when},
          {"then", r.then},
          {"category", r.category},
          {"question", r.question},
          {"sources", sources},
          {"support", r.support},
          {"retrieved", r.retrieved},
          {"created", FormatTime(r.created_ns)},
          {"updated", FormatTime(r.updated_ns)}};
}

// The export format is RuleJson's; embeddings are not exported (each server embeds the
// questions in its own rule space on import).
Result<Rule> RuleFromJson(const json& j, size_t index) {
  const std::string where = "rule " + std::to_string(index);
  try {
    Rule r;
    r.key = j.at("key").get<std::string>();
    auto form = ParseRuleForm(j.at("form").get<std::string>());
    if (!form.ok()) return form.status().WithContext(where);
    r.form = *form;
    r.when = j.at("when").get<std::string>();
    r.then = j.at("then").get<std::string>();
    r.category = j.value("category", "");
    r.question = j.value("question", "");
    for (const auto& s : j.value("sources", json::array())) {
      r.sources.push_back(
          {s.at("episode_id").get<std::string>(), s.value("steps", std::vector<uint32_t>{})});
    }
    return r;
  } catch (const json::exception& e) {
    return Status::InvalidArgument(where + ": " + e.what());
  }
}

std::string RuleLine(const Rule& r) {
  char head[160];
  std::snprintf(head, sizeof head, "%-22s %-22s support %-3u retrieved %-4u %s\n",
                r.rule_id.c_str(), r.key.c_str(), r.support, r.retrieved,
                r.category.empty() ? "-" : r.category.c_str());
  return std::string(head) + "    " + RuleText(r) + "\n";
}

class RulesExtractCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "extract",
        "Extract rules from ended episodes with ground truth; resumable: episodes already "
        "extracted are skipped");
    app->add_option("--split", split_, "Only episodes of this split (default train)");
    app->add_option("--env", env_, "Only episodes of this environment");
    app->add_option("--episodes", episodes_, "Exactly these episodes (repeatable)");
    app->add_flag("--no-progress", no_progress_, "No progress bar");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    std::vector<std::string> ids = episodes_;
    if (ids.empty()) {
      EpisodeFilter f;
      f.environment_id = env_;
      auto split = ParseSplit(split_);
      if (!split.ok()) return ctx.Fail(split.status());
      f.split = *split;
      f.page_size = 1000;
      do {
        auto page = (*client)->ListEpisodes(f, ctx.Call());
        if (!page.ok()) return ctx.Fail(page.status());
        for (const Episode& e : page->episodes) {
          if (e.ended()) ids.push_back(e.episode_id);
        }
        f.page_token = page->next_page_token;
      } while (!f.page_token.empty());
    }
    std::unique_ptr<Progress> bar;
    if (!no_progress_ && !ctx.json()) bar = std::make_unique<Progress>("rules", ids.size());
    json done = json::array();
    size_t extracted = 0, skipped = 0, failed = 0, added = 0, merged = 0;
    std::ostringstream errors;
    for (size_t i = 0; i < ids.size(); ++i) {
      // Extraction may call a model: allow it time.
      auto r = (*client)->ExtractRules(ids[i], {std::max(ctx.options().timeout_ms, 120000)});
      if (!r.ok()) {
        ++failed;
        errors << "  " << ids[i] << ": " << r.status().ToString() << "\n";
        done.push_back({{"episode_id", ids[i]}, {"error", r.status().ToString()}});
      } else {
        (r->already_extracted ? skipped : extracted) += 1;
        added += r->added.size();
        merged += r->merged.size();
        done.push_back({{"episode_id", ids[i]},
                        {"already_extracted", r->already_extracted},
                        {"threshold", r->record.threshold},
                        {"outcome", r->record.outcome},
                        {"deviations", r->record.deviations},
                        {"added", r->added.size()},
                        {"merged", r->merged.size()}});
      }
      if (bar) bar->Update(i + 1);
    }
    if (bar) bar->Finish();
    std::ostringstream t;
    t << ids.size() << " episodes: " << extracted << " extracted, " << skipped
      << " already extracted, " << failed << " failed; " << added << " rules added, " << merged
      << " merged into near-duplicates\n"
      << errors.str();
    const int rc = ctx.Print({{"episodes", done},
                              {"extracted", extracted},
                              {"skipped", skipped},
                              {"failed", failed},
                              {"added", added},
                              {"merged", merged}},
                             t.str());
    return failed > 0 ? kExitFailed : rc;
  }

 private:
  std::string split_ = "train", env_;
  std::vector<std::string> episodes_;
  bool no_progress_ = false;
};

class RulesListCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("list", "List the stored rules");
    app->add_option("--category", category_, "Only rules of this question category");
    app->add_option("--key", key_, "Only rules keyed to this variable or function of P");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto rules = (*client)->ListRules(category_, key_, ctx.Call());
    if (!rules.ok()) return ctx.Fail(rules.status());
    json j = json::array();
    std::string t;
    for (const Rule& r : *rules) {
      j.push_back(RuleJson(r));
      t += RuleLine(r);
    }
    return ctx.Print(j, t + std::to_string(rules->size()) + " rules\n");
  }

 private:
  std::string category_, key_;
};

class RulesShowCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("show", "Show one rule with its provenance");
    app->add_option("RULE", rule_id_, "Rule id")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto rules = (*client)->ListRules("", "", ctx.Call());
    if (!rules.ok()) return ctx.Fail(rules.status());
    for (const Rule& r : *rules) {
      if (r.rule_id != rule_id_) continue;
      std::ostringstream t;
      t << RuleLine(r) << "question  " << r.question << "\n";
      for (const auto& s : r.sources) {
        t << "source    " << s.episode_id << " steps";
        for (uint32_t step : s.steps) t << " " << step;
        t << "\n";
      }
      return ctx.Print(RuleJson(r), t.str());
    }
    return ctx.Fail(Status::NotFound("unknown rule '" + rule_id_ + "'"));
  }

 private:
  std::string rule_id_;
};

class RulesQueryCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "query", "The rules for a question, and the system-prompt block of them");
    app->add_option("QUESTION", query_.question, "The question or instruction")->required();
    app->add_option("-k", query_.k, "How many rules (default 5)")->check(CLI::Range(1, 100));
    app->add_option("--category", query_.category, "Only rules of this category");
    app->add_flag("--prompt", prompt_only_, "Print only the system-prompt block");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto r = (*client)->QueryRules(query_, ctx.Call());
    if (!r.ok()) return ctx.Fail(r.status());
    json rules = json::array();
    std::ostringstream t;
    for (const ScoredRule& s : r->rules) {
      json j = RuleJson(s.rule);
      j["similarity"] = s.similarity;
      rules.push_back(j);
      char sim[32];
      std::snprintf(sim, sizeof sim, "%.2f  ", s.similarity);
      t << sim << RuleLine(s.rule);
    }
    if (prompt_only_ && !ctx.json()) {
      std::fputs(r->prompt.c_str(), stdout);
      return kExitOk;
    }
    t << "\n" << r->prompt;
    return ctx.Print({{"rules", rules}, {"prompt", r->prompt}}, t.str());
  }

 private:
  RuleQuery query_;
  bool prompt_only_ = false;
};

class RulesDeleteCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("delete", "Delete a rule");
    app->add_option("RULE", rule_id_, "Rule id")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto deleted = (*client)->DeleteRule(rule_id_, ctx.Call());
    if (!deleted.ok()) return ctx.Fail(deleted.status());
    if (!*deleted) return ctx.Fail(Status::NotFound("unknown rule '" + rule_id_ + "'"));
    return ctx.Print({{"deleted", rule_id_}}, "deleted " + rule_id_ + "\n");
  }

 private:
  std::string rule_id_;
};

class RulesExportCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("export", "Write every rule to a JSON file");
    app->add_option("FILE", file_, "Output file")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto rules = (*client)->ListRules("", "", ctx.Call());
    if (!rules.ok()) return ctx.Fail(rules.status());
    json j = {{"format", "himm-rules"}, {"version", 1}, {"rules", json::array()}};
    for (const Rule& r : *rules) j["rules"].push_back(RuleJson(r));
    const std::string text = j.dump(1) + "\n";
    if (auto st = WriteFileBytes(file_, std::vector<uint8_t>(text.begin(), text.end())); !st.ok()) {
      return ctx.Fail(st);
    }
    return ctx.Print({{"file", file_}, {"rules", rules->size()}},
                     "wrote " + std::to_string(rules->size()) + " rules to " + file_ + "\n");
  }

 private:
  std::string file_;
};

class RulesImportCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "import", "Store the rules of an export; near-duplicates merge into stored rules");
    app->add_option("FILE", file_, "A file written by rules export")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto bytes = ReadFileBytes(file_);
    if (!bytes.ok()) return ctx.Fail(bytes.status());
    json j;
    try {
      j = json::parse(bytes->begin(), bytes->end());
    } catch (const json::exception& e) {
      return ctx.Fail(Status::InvalidArgument(file_ + " is not JSON: " + e.what()));
    }
    if (!j.is_object() || j.value("format", "") != "himm-rules" || !j.contains("rules")) {
      return ctx.Fail(Status::InvalidArgument(file_ + " is not a himm rules export"));
    }
    std::vector<Rule> rules;
    for (size_t i = 0; i < j["rules"].size(); ++i) {
      auto r = RuleFromJson(j["rules"][i], i);
      if (!r.ok()) return ctx.Fail(r.status().WithContext(file_));
      rules.push_back(std::move(r).value());
    }
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto added = (*client)->ImportRules(rules, ctx.Call());
    if (!added.ok()) return ctx.Fail(added.status());
    const size_t merged = rules.size() - *added;
    return ctx.Print({{"added", *added}, {"merged", merged}},
                     std::to_string(*added) + " rules added, " + std::to_string(merged) +
                         " merged into stored rules\n");
  }

 private:
  std::string file_;
};

}  // namespace

std::vector<std::unique_ptr<Command>> MakeRulesCommands() {
  std::vector<std::unique_ptr<Command>> out;
  out.push_back(std::make_unique<RulesExtractCommand>());
  out.push_back(std::make_unique<RulesListCommand>());
  out.push_back(std::make_unique<RulesShowCommand>());
  out.push_back(std::make_unique<RulesQueryCommand>());
  out.push_back(std::make_unique<RulesDeleteCommand>());
  out.push_back(std::make_unique<RulesExportCommand>());
  out.push_back(std::make_unique<RulesImportCommand>());
  return out;
}

}  // namespace himm::ctl
