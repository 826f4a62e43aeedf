#include <spdlog/spdlog.h>

#include <mutex>
#include <set>

#include "himm/common/text.h"
#include "proto/himm_store.pb.h"
#include "sql_stores.h"
#include "text_repair.h"

namespace himm::server {
namespace {

constexpr const char* kRuleSelect =
    "SELECT id, uid, key, form, body, category, question, space, embedding, support, "
    "retrieved, created_ns, updated_ns FROM rules ";

std::vector<uint8_t> StepsBlob(const std::vector<uint32_t>& steps) {
  proto::DeviationSteps d;
  for (uint32_t s : steps) d.add_steps(s);
  return ProtoBlob(d);
}
std::vector<uint32_t> StepsFromBlob(const std::vector<uint8_t>& blob) {
  proto::DeviationSteps d;
  if (!d.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) return {};
  return {d.steps().begin(), d.steps().end()};
}

// Logs a rule whose body does not parse, once per rule and process.
void NoteCorruptRule(const std::string& rule_id) {
  static std::mutex mu;
  static std::set<std::string> noted;
  std::lock_guard lock(mu);
  if (noted.size() < 4096 && noted.insert(rule_id).second) {
    spdlog::error(
        "event=rule_skipped rule_id={} reason=\"body does not parse\" (reads skip it; "
        "himmctl status --check lists it)",
        Printable(rule_id));
  }
}

// Reads every row of a kRuleSelect statement, with the sources, and resets it. A rule whose
// body does not parse is skipped when `skip_corrupt`, else DATA_LOSS.
Result<std::vector<Rule>> ReadRules(Connection& c, Statement& st, bool skip_corrupt = true) {
  std::vector<std::pair<int64_t, Rule>> rows;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    Rule r;
    r.rule_id = st.Text(1);
    r.key = st.Text(2);
    if (auto form = ParseRuleForm(st.Text(3)); form.ok()) r.form = *form;
    const auto body = ParseRuleBody(st.Blob(4));
    if (!body) {
      // One unreadable rule must not hide the others: it is skipped (GetRule of it says
      // DATA_LOSS) and `status --check` names it.
      if (skip_corrupt) {
        NoteCorruptRule(r.rule_id);
        continue;
      }
      st.Reset();
      return Status::DataLoss("rule " + Printable(r.rule_id) +
                              ": body is corrupt (delete it with himmctl rules delete)");
    }
    r.when = body->first;
    r.then = body->second;
    r.category = st.Text(5);
    r.question = st.Text(6);
    r.question_embedding = {st.Text(7), BlobFloats(st.Blob(8))};
    r.support = static_cast<uint32_t>(st.Int(9));
    r.retrieved = static_cast<uint32_t>(st.Int(10));
    r.created_ns = st.Int(11);
    r.updated_ns = st.Int(12);
    rows.emplace_back(st.Int(0), std::move(r));
  }
  st.Reset();
  HIMM_ASSIGN_OR_RETURN(Statement * src,
                        c.Prepare("SELECT episode_uid, steps FROM rule_sources WHERE rule_id = ? "
                                  "ORDER BY episode_uid"));
  std::vector<Rule> out;
  for (auto& [id, r] : rows) {
    src->Bind(1, id);
    while (true) {
      HIMM_ASSIGN_OR_RETURN(bool row, src->Step());
      if (!row) break;
      r.sources.push_back({src->Text(0), StepsFromBlob(src->Blob(1))});
    }
    src->Reset();
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace

Result<std::vector<Rule>> SqlRules::ListRules(const std::string& category,
                                              const std::string& key) const {
  return db_.Read([&](Connection& c) -> Result<std::vector<Rule>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare(std::string(kRuleSelect) +
                  "WHERE (?1 = '' OR category = ?1) AND (?2 = '' OR key = ?2) ORDER BY id"));
    st->Bind(1, category).Bind(2, key);
    return ReadRules(c, *st);
  });
}

Result<Rule> SqlRules::GetRule(const std::string& rule_id) const {
  return db_.Read([&](Connection& c) -> Result<Rule> {
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare(std::string(kRuleSelect) + "WHERE uid = ?1"));
    st->Bind(1, rule_id);
    HIMM_ASSIGN_OR_RETURN(auto rules, ReadRules(c, *st, /*skip_corrupt=*/false));
    if (rules.empty()) return Status::NotFound("unknown rule " + Printable(rule_id));
    return std::move(rules[0]);
  });
}

Result<std::optional<ExtractionRecord>> SqlRules::GetExtraction(
    const std::string& episode_id) const {
  return db_.Read([&](Connection& c) -> Result<std::optional<ExtractionRecord>> {
    HIMM_ASSIGN_OR_RETURN(
        Statement * st,
        c.Prepare("SELECT extractor, threshold, outcome, deviations, rules_added, rules_merged, "
                  "extracted_ns, pseudocode FROM rule_extractions WHERE episode_uid = ?"));
    st->Bind(1, episode_id);
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    std::optional<ExtractionRecord> out;
    if (row) {
      ExtractionRecord r;
      r.episode_id = episode_id;
      r.extractor = st->Text(0);
      r.threshold = st->Real(1);
      r.outcome = st->Text(2);
      r.deviations = StepsFromBlob(st->Blob(3));
      r.rules_added = static_cast<uint32_t>(st->Int(4));
      r.rules_merged = static_cast<uint32_t>(st->Int(5));
      r.extracted_ns = st->Int(6);
      r.pseudocode = st->Text(7);
      out = std::move(r);
    }
    st->Reset();
    return out;
  });
}

Status SqlRules::ApplyRules(const std::vector<RuleWrite>& writes,
                            const std::optional<ExtractionRecord>& record) {
  const int64_t now = db_.clock().NowNs();
  return db_.Write([&](Connection& c) -> Status {
    for (const RuleWrite& w : writes) {
      const Rule& r = w.rule;
      HIMM_ASSIGN_OR_RETURN(Statement * q, c.Prepare("SELECT id FROM rules WHERE uid = ?"));
      q->Bind(1, r.rule_id);
      HIMM_ASSIGN_OR_RETURN(bool exists, q->Step());
      int64_t id = exists ? q->Int(0) : 0;
      q->Reset();
      if (!exists && w.merge) return Status::NotFound("unknown rule '" + r.rule_id + "'");
      if (!exists) {
        proto::RuleBody body;
        body.set_when(r.when);
        body.set_then(r.then);
        const auto body_blob = ProtoBlob(body);
        const auto emb = FloatBlob(r.question_embedding.values);
        HIMM_ASSIGN_OR_RETURN(
            Statement * ins,
            c.Prepare("INSERT INTO rules (uid, key, form, body, category, question, space, "
                      "embedding, support, retrieved, created_ns, updated_ns) "
                      "VALUES (?,?,?,?,?,?,?,?,?,?,?,?) RETURNING id"));
        ins->Bind(1, r.rule_id)
            .Bind(2, r.key)
            .Bind(3, ToString(r.form))
            .BindBlob(4, body_blob.data(), body_blob.size())
            .Bind(5, r.category)
            .Bind(6, r.question)
            .Bind(7, r.question_embedding.space)
            .BindBlob(8, emb.data(), emb.size())
            .Bind(9, int64_t{r.sources.empty() ? 1 : static_cast<int64_t>(r.sources.size())})
            .Bind(10, int64_t{r.retrieved})
            .Bind(11, r.created_ns ? r.created_ns : now)
            .Bind(12, now);
        HIMM_ASSIGN_OR_RETURN(id, InsertReturningId(*ins));
      }
      for (const RuleSource& src : r.sources) {
        HIMM_ASSIGN_OR_RETURN(Statement * add,
                              c.Prepare("INSERT INTO rule_sources (rule_id, episode_uid, "
                                        "steps) VALUES (?,?,?) ON CONFLICT DO NOTHING"));
        const auto steps = StepsBlob(src.steps);
        HIMM_RETURN_IF_ERROR(
            add->Bind(1, id).Bind(2, src.episode_id).BindBlob(3, steps.data(), steps.size()).Run());
        if (exists && c.Changes() > 0) {
          HIMM_ASSIGN_OR_RETURN(Statement * up, c.Prepare("UPDATE rules SET support = support + 1, "
                                                          "updated_ns = ? WHERE id = ?"));
          HIMM_RETURN_IF_ERROR(up->Bind(1, now).Bind(2, id).Run());
        }
      }
    }
    if (!record) return Status::Ok();
    const auto devs = StepsBlob(record->deviations);
    HIMM_ASSIGN_OR_RETURN(
        Statement * rec,
        c.Prepare("INSERT INTO rule_extractions (episode_uid, extracted_ns, extractor, "
                  "threshold, outcome, deviations, rules_added, rules_merged, pseudocode) "
                  "VALUES (?,?,?,?,?,?,?,?,?)"));
    return rec->Bind(1, record->episode_id)
        .Bind(2, now)
        .Bind(3, record->extractor)
        .Bind(4, record->threshold)
        .Bind(5, record->outcome)
        .BindBlob(6, devs.data(), devs.size())
        .Bind(7, int64_t{record->rules_added})
        .Bind(8, int64_t{record->rules_merged})
        .Bind(9, record->pseudocode)
        .Run();
  });
}

Result<bool> SqlRules::DeleteRule(const std::string& rule_id) {
  bool deleted = false;
  HIMM_RETURN_IF_ERROR(db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * st, c.Prepare("DELETE FROM rules WHERE uid = ?"));
    HIMM_RETURN_IF_ERROR(st->Bind(1, rule_id).Run());
    deleted = c.Changes() > 0;
    return Status::Ok();
  }));
  return deleted;
}

Status SqlRules::CountRetrievals(const std::vector<std::string>& rule_ids) {
  if (rule_ids.empty()) return Status::Ok();
  return db_.Write([&](Connection& c) -> Status {
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare("UPDATE rules SET retrieved = retrieved + 1 WHERE uid = ?"));
    for (const auto& id : rule_ids) HIMM_RETURN_IF_ERROR(st->Bind(1, id).Run());
    return Status::Ok();
  });
}

}  // namespace himm::server
