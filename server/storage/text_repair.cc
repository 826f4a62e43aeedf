#include "text_repair.h"

#include <spdlog/spdlog.h>

#include <functional>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "himm/common/text.h"
#include "proto/himm_store.pb.h"

namespace himm::server {
namespace {

std::optional<std::string_view> TextArgument(sqlite3_value* v) {
  if (sqlite3_value_type(v) != SQLITE_TEXT) return std::nullopt;
  const auto* data = reinterpret_cast<const char*>(sqlite3_value_text(v));
  return std::string_view(data, static_cast<size_t>(sqlite3_value_bytes(v)));
}

void TextProblemFunction(sqlite3_context* ctx, int, sqlite3_value** argv) {
  const auto text = TextArgument(argv[0]);
  const auto problem = text ? TextProblem(*text) : std::nullopt;
  if (!problem) {
    sqlite3_result_null(ctx);
    return;
  }
  sqlite3_result_text(ctx, problem->c_str(), static_cast<int>(problem->size()), SQLITE_TRANSIENT);
}

void RepairTextFunction(sqlite3_context* ctx, int, sqlite3_value** argv) {
  const auto text = TextArgument(argv[0]);
  if (!text) {
    sqlite3_result_value(ctx, argv[0]);
    return;
  }
  const std::string repaired = RepairUtf8(*text, /*replace_nul=*/true);
  sqlite3_result_text(ctx, repaired.c_str(), static_cast<int>(repaired.size()), SQLITE_TRANSIENT);
}

// Every column declared TEXT, as (table, column).
Result<std::vector<std::pair<std::string, std::string>>> TextColumns(Connection& c) {
  HIMM_ASSIGN_OR_RETURN(
      Statement * st,
      c.Prepare("SELECT m.name, p.name FROM sqlite_schema AS m JOIN pragma_table_info(m.name) "
                "AS p WHERE m.type = 'table' AND m.name NOT LIKE 'sqlite_%' AND "
                "upper(p.type) = 'TEXT' ORDER BY m.name, p.cid"));
  std::vector<std::pair<std::string, std::string>> out;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) break;
    out.emplace_back(st->Text(0), st->Text(1));
  }
  st->Reset();
  return out;
}

std::string Quoted(const std::string& name) { return "\"" + name + "\""; }

// A blob of protobuf text fields: the message read without the UTF-8 check, repaired.
struct TextBlob {
  const char* table;
  const char* key;     // the column that names the row in reports
  const char* column;  // the blob
  const char* effect;  // what reads do with a blob that does not parse
  // Whether the blob parses as stored; the repaired blob, or nullopt when it cannot be read.
  std::function<bool(const std::vector<uint8_t>&)> parses;
  std::function<std::optional<std::vector<uint8_t>>(const std::vector<uint8_t>&)> repaired;
};

bool RuleBodyParses(const std::vector<uint8_t>& b) { return ParseRuleBody(b).has_value(); }
bool StepLogParses(const std::vector<uint8_t>& b) { return ParseStepLog(b).has_value(); }

template <typename Msg>
std::vector<uint8_t> Serialized(const Msg& m) {
  std::vector<uint8_t> out(m.ByteSizeLong());
  m.SerializeToArray(out.data(), static_cast<int>(out.size()));
  return out;
}

const std::vector<TextBlob>& TextBlobs() {
  static const std::vector<TextBlob> kBlobs = {
      {"rules", "uid", "body", "reads skip it", RuleBodyParses,
       [](const std::vector<uint8_t>& b) -> std::optional<std::vector<uint8_t>> {
         proto::RuleBodyBytes raw;
         if (!raw.ParseFromArray(b.data(), static_cast<int>(b.size()))) return std::nullopt;
         proto::RuleBody body;
         body.set_when(RepairUtf8(raw.when(), true));
         body.set_then(RepairUtf8(raw.then(), true));
         return Serialized(body);
       }},
      {"observations", "id", "log", "reading the observation fails", StepLogParses,
       [](const std::vector<uint8_t>& b) -> std::optional<std::vector<uint8_t>> {
         proto::StepLogBytes raw;
         if (!raw.ParseFromArray(b.data(), static_cast<int>(b.size()))) return std::nullopt;
         proto::StepLog log;
         log.set_decision_log(RepairUtf8(raw.decision_log(), true));
         return Serialized(log);
       }},
  };
  return kBlobs;
}

// A row of a TextBlob that does not parse: what names it, its rowid and its bytes.
struct UnparsedRow {
  std::string key;
  int64_t rowid = 0;
  std::vector<uint8_t> bytes;
};

// The rows of `blob` that do not parse.
Result<std::vector<UnparsedRow>> UnparsedRows(Connection& c, const TextBlob& blob) {
  HIMM_ASSIGN_OR_RETURN(
      Statement * st, c.Prepare(std::string("SELECT id, ") + blob.key + ", " + blob.column +
                                " FROM " + blob.table + " WHERE " + blob.column + " IS NOT NULL"));
  std::vector<UnparsedRow> out;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) break;
    auto bytes = st->Blob(2);
    if (!blob.parses(bytes)) out.push_back({st->Text(1), st->Int(0), std::move(bytes)});
  }
  st->Reset();
  return out;
}

// Runs `fn` in a savepoint of its own: its changes are kept when it succeeds, rolled back
// (and its error returned) when it fails, and the surrounding transaction goes on.
Status InSavepoint(Connection& c, const std::function<Status()>& fn) {
  HIMM_RETURN_IF_ERROR(c.Exec("SAVEPOINT text_repair"));
  Status st = fn();
  if (!st.ok()) (void)c.Exec("ROLLBACK TO text_repair");
  HIMM_RETURN_IF_ERROR(c.Exec("RELEASE text_repair"));
  return st;
}

Status RepairColumns(Connection& c) {
  HIMM_ASSIGN_OR_RETURN(auto columns, TextColumns(c));
  for (const auto& entry : columns) {
    // Named, not bound: clang 14 cannot capture a structured binding in the lambda below.
    const std::string& table = entry.first;
    const std::string& column = entry.second;
    const std::string col = Quoted(column);
    int repaired = 0;
    Status st = InSavepoint(c, [&]() -> Status {
      HIMM_RETURN_IF_ERROR(c.Exec("UPDATE OR IGNORE " + Quoted(table) + " SET " + col +
                                  " = himm_repair_text(" + col + ") WHERE himm_text_problem(" +
                                  col + ") IS NOT NULL"));
      repaired = c.Changes();
      return Status::Ok();
    });
    if (!st.ok()) {
      spdlog::warn("event=text_unrepaired column={}.{} reason=\"{}\"", table, column, st.message());
    } else if (repaired > 0) {
      spdlog::warn("event=text_repaired column={}.{} values={} (bad bytes now U+FFFD)", table,
                   column, repaired);
    }
  }
  return Status::Ok();
}

Status RepairBlobs(Connection& c) {
  for (const TextBlob& blob : TextBlobs()) {
    HIMM_ASSIGN_OR_RETURN(auto rows, UnparsedRows(c, blob));
    HIMM_ASSIGN_OR_RETURN(Statement * put, c.Prepare(std::string("UPDATE ") + blob.table + " SET " +
                                                     blob.column + " = ? WHERE id = ?"));
    for (const auto& [key, rowid, bytes] : rows) {
      const auto repaired = blob.repaired(bytes);
      if (!repaired) {
        spdlog::warn("event=text_unrepaired column={}.{} {}={} reason=\"does not parse; {}\"",
                     blob.table, blob.column, blob.key, Printable(key), blob.effect);
        continue;
      }
      put->BindBlob(1, repaired->data(), repaired->size()).Bind(2, rowid);
      HIMM_RETURN_IF_ERROR(put->Run());
      spdlog::warn("event=text_repaired column={}.{} {}={} (bad bytes now U+FFFD)", blob.table,
                   blob.column, blob.key, Printable(key));
    }
  }
  return Status::Ok();
}

}  // namespace

std::optional<std::pair<std::string, std::string>> ParseRuleBody(const std::vector<uint8_t>& blob) {
  proto::RuleBodyBytes raw;
  if (!raw.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) return std::nullopt;
  if (TextProblem(raw.when()) || TextProblem(raw.then())) return std::nullopt;
  return std::pair{raw.when(), raw.then()};
}

std::optional<std::string> ParseStepLog(const std::vector<uint8_t>& blob) {
  proto::StepLogBytes raw;
  if (!raw.ParseFromArray(blob.data(), static_cast<int>(blob.size()))) return std::nullopt;
  if (TextProblem(raw.decision_log())) return std::nullopt;
  return raw.decision_log();
}

void RegisterTextFunctions(sqlite3* db) {
  constexpr int kFlags = SQLITE_UTF8 | SQLITE_DETERMINISTIC | SQLITE_INNOCUOUS;
  sqlite3_create_function(db, "himm_text_problem", 1, kFlags, nullptr, TextProblemFunction, nullptr,
                          nullptr);
  sqlite3_create_function(db, "himm_repair_text", 1, kFlags, nullptr, RepairTextFunction, nullptr,
                          nullptr);
}

Status RepairStoredText(Connection& conn) {
  HIMM_RETURN_IF_ERROR(RepairColumns(conn));
  return RepairBlobs(conn);
}

Result<std::string> CheckStoredText(Connection& c) {
  std::string out;
  auto add = [&](const std::string& problem) { out += (out.empty() ? "" : "; ") + problem; };
  // PostgreSQL refuses text that is not UTF-8 or holds NUL in a UTF8 database, the only kind
  // the store opens: only SQLite's columns need the check.
  std::vector<std::pair<std::string, std::string>> columns;
  if (c.dialect() == Dialect::kSqlite) {
    HIMM_ASSIGN_OR_RETURN(columns, TextColumns(c));
  }
  for (const auto& [table, column] : columns) {
    const std::string col = Quoted(column);
    HIMM_ASSIGN_OR_RETURN(Statement * st,
                          c.Prepare("SELECT COUNT(*) FROM " + Quoted(table) +
                                    " WHERE himm_text_problem(" + col + ") IS NOT NULL"));
    HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
    const int64_t bad = row ? st->Int(0) : 0;
    st->Reset();
    if (bad > 0) {
      add(table + "." + column + ": " + std::to_string(bad) +
          (bad == 1 ? " value is not UTF-8 or holds NUL" : " values are not UTF-8 or hold NUL"));
    }
  }
  for (const TextBlob& blob : TextBlobs()) {
    HIMM_ASSIGN_OR_RETURN(auto rows, UnparsedRows(c, blob));
    for (size_t i = 0; i < rows.size() && i < 20; ++i) {
      add(std::string(blob.table) + "." + blob.column + " of " + Printable(rows[i].key) +
          " does not parse (" + blob.effect + ")");
    }
    if (rows.size() > 20) add(std::to_string(rows.size() - 20) + " more");
  }
  return out.empty() ? "ok" : out;
}

}  // namespace himm::server
