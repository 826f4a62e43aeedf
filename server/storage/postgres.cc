#include "postgres.h"

#include <endian.h>
#include <spdlog/spdlog.h>

#include <charconv>
#include <cmath>
#include <cstring>

namespace himm::server {
namespace {

// Type OIDs (PostgreSQL's pg_type.dat), fixed across versions.
constexpr Oid kBool = 16, kBytea = 17, kName = 19, kInt8 = 20, kInt2 = 21, kInt4 = 23, kText = 25,
              kOid = 26, kJson = 114, kFloat4 = 700, kFloat8 = 701, kUnknown = 705, kBpchar = 1042,
              kVarchar = 1043, kNumeric = 1700;

// The SQLSTATE of a failed result: what a caller can do about it.
Code CodeOfSqlState(std::string_view state) {
  auto cls = [&](std::string_view c) { return state.substr(0, 2) == c; };
  if (cls("08") || cls("57") || cls("40") || state == "25006" || state == "55P03" ||
      state == "53300") {
    // Connection lost, server shutting down or a standby, serialization failure, deadlock,
    // lock not available, too many connections: a retry may succeed.
    return Code::kUnavailable;
  }
  if (cls("53")) return Code::kResourceExhausted;  // disk full, out of memory
  if (state == "XX001" || state == "XX002") return Code::kDataLoss;
  if (cls("22")) return Code::kInvalidArgument;     // a value the column cannot hold
  if (cls("28")) return Code::kFailedPrecondition;  // authorization
  return Code::kInternal;
}

void LogNotice(void*, const char* message) {
  std::string_view m(message);
  while (!m.empty() && m.back() == '\n') m.remove_suffix(1);
  spdlog::debug("event=postgresql_notice message=\"{}\"", m);
}

// `sql` with `?` and `?N` as `$M`, M counting the distinct parameters in order of first use;
// `slot_of[N]` is M - 1. Quoted text and identifiers are left as they are.
std::string Translate(const std::string& sql, std::vector<int>& slot_of) {
  std::string out;
  out.reserve(sql.size() + 16);
  int next_plain = 0, slots = 0;
  char quote = 0;
  for (size_t i = 0; i < sql.size(); ++i) {
    const char ch = sql[i];
    if (quote != 0) {
      out += ch;
      if (ch == quote) quote = 0;
      continue;
    }
    if (ch == '\'' || ch == '"') {
      quote = ch;
      out += ch;
      continue;
    }
    if (ch != '?') {
      out += ch;
      continue;
    }
    int n = 0;
    size_t j = i + 1;
    while (j < sql.size() && sql[j] >= '0' && sql[j] <= '9') n = n * 10 + (sql[j++] - '0');
    if (j == i + 1) n = ++next_plain;
    i = j - 1;
    if (static_cast<int>(slot_of.size()) <= n) slot_of.resize(static_cast<size_t>(n) + 1, -1);
    if (slot_of[static_cast<size_t>(n)] < 0) slot_of[static_cast<size_t>(n)] = slots++;
    out += '$' + std::to_string(slot_of[static_cast<size_t>(n)] + 1);
  }
  return out;
}

uint16_t Be16(const char* p) {
  uint16_t v;
  std::memcpy(&v, p, 2);
  return be16toh(v);
}
uint32_t Be32(const char* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return be32toh(v);
}
uint64_t Be64(const char* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  return be64toh(v);
}

// A binary NUMERIC (ndigits, weight, sign, dscale, then base-10000 digits): its integer part,
// and its value as a double. SUM over bigint gives one.
struct Numeric {
  int64_t integer = 0;
  double real = 0;
};
Numeric DecodeNumeric(std::string_view b) {
  Numeric n;
  if (b.size() < 8) return n;
  const int ndigits = static_cast<int16_t>(Be16(b.data()));
  const int weight = static_cast<int16_t>(Be16(b.data() + 2));
  const uint16_t sign = Be16(b.data() + 4);
  if (sign == 0xC000 || ndigits < 0 || b.size() < 8 + 2 * static_cast<size_t>(ndigits)) {
    n.real = std::nan("");
    return n;
  }
  __int128 integer = 0;
  for (int i = 0; i < ndigits; ++i) {
    const int digit = Be16(b.data() + 8 + 2 * i);
    const int exponent = weight - i;
    n.real += digit * std::pow(10000.0, exponent);
    if (exponent >= 0 && integer < (__int128{1} << 80)) integer = integer * 10000 + digit;
  }
  for (int e = weight - ndigits; e >= 0 && integer < (__int128{1} << 80); --e) integer *= 10000;
  const __int128 max = INT64_MAX;
  if (integer > max) integer = max;
  n.integer = static_cast<int64_t>(integer);
  if (sign == 0x4000) {
    n.integer = -n.integer;
    n.real = -n.real;
  }
  return n;
}

}  // namespace

Result<std::unique_ptr<PgConnection>> PgConnection::Open(const std::string& conninfo) {
  const char* keywords[] = {"dbname", "fallback_application_name", nullptr};
  const char* values[] = {conninfo.c_str(), "himmd", nullptr};
  PGconn* conn = PQconnectdbParams(keywords, values, 1);
  if (conn == nullptr) return Status::Unavailable("cannot connect to PostgreSQL: out of memory");
  if (PQstatus(conn) != CONNECTION_OK) {
    std::string msg = PQerrorMessage(conn);
    while (!msg.empty() && msg.back() == '\n') msg.pop_back();
    PQfinish(conn);
    // Refused (a password, a missing database) stays refused; no answer may pass.
    const bool refused = msg.find("FATAL") != std::string::npos;
    const std::string why = "cannot connect to PostgreSQL: " + msg;
    return refused ? Status::FailedPrecondition(why) : Status::Unavailable(why);
  }
  PQsetNoticeProcessor(conn, LogNotice, nullptr);
  std::unique_ptr<PgConnection> out(new PgConnection(conn));
  if (PQsetClientEncoding(conn, "UTF8") != 0) return out->ErrorOf(nullptr, "client encoding");
  return out;
}

PgConnection::~PgConnection() {
  cache_.clear();
  PQfinish(conn_);
}

bool PgConnection::InTransaction() const {
  const PGTransactionStatusType t = PQtransactionStatus(conn_);
  return t == PQTRANS_INTRANS || t == PQTRANS_INERROR || t == PQTRANS_ACTIVE;
}

Status PgConnection::ErrorOf(const PGresult* result, std::string_view what) const {
  std::string msg = result != nullptr ? PQresultErrorMessage(result) : PQerrorMessage(conn_);
  while (!msg.empty() && msg.back() == '\n') msg.pop_back();
  if (msg.empty()) msg = "unknown error";
  const char* state = result != nullptr ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
  const Code code = state != nullptr ? CodeOfSqlState(state)
                    : !Healthy()     ? Code::kUnavailable
                                     : Code::kInternal;
  return Status(code, std::string(what) + ": " + msg);
}

Status PgConnection::Exec(std::string_view sql) {
  const std::string s(sql);
  PGresult* r = PQexec(conn_, s.c_str());
  const ExecStatusType st = PQresultStatus(r);
  Status out = Status::Ok();
  if (r == nullptr || (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK)) {
    out = ErrorOf(r, "postgresql (in: " + s.substr(0, 80) + ")");
  } else {
    const char* n = PQcmdTuples(r);
    changes_ = n != nullptr && *n != '\0' ? std::atoll(n) : 0;
  }
  PQclear(r);
  return out;
}

Result<Statement*> PgConnection::Prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) it = cache_.emplace(sql, std::make_unique<PgStatement>(this, sql)).first;
  it->second->Reset();
  return it->second.get();
}

Result<std::string> PgConnection::Prepared(const std::string& sql, const std::vector<Oid>& types) {
  std::string key = sql;
  key += '\0';
  for (const Oid t : types) key += std::to_string(t) + ",";
  const auto it = prepared_.find(key);
  if (it != prepared_.end()) return it->second;
  const std::string name = "himm_" + std::to_string(prepared_.size() + 1);
  PGresult* r =
      PQprepare(conn_, name.c_str(), sql.c_str(), static_cast<int>(types.size()), types.data());
  Status st = PQresultStatus(r) == PGRES_COMMAND_OK
                  ? Status::Ok()
                  : ErrorOf(r, "prepare '" + sql.substr(0, 60) + "'");
  PQclear(r);
  HIMM_RETURN_IF_ERROR(st);
  prepared_.emplace(std::move(key), name);
  return name;
}

PgStatement::PgStatement(PgConnection* conn, const std::string& sql)
    : conn_(conn), original_(sql), sql_(Translate(sql, slot_of_)) {
  int slots = 0;
  for (const int s : slot_of_) slots = std::max(slots, s + 1);
  params_.resize(static_cast<size_t>(slots));
}

PgStatement::~PgStatement() { PQclear(result_); }

Statement& PgStatement::Set(int i, Oid type, bool binary, std::string value, bool null) {
  if (i < 0 || i >= static_cast<int>(slot_of_.size()) || slot_of_[static_cast<size_t>(i)] < 0) {
    if (bind_error_.empty()) {
      bind_error_ = "cannot bind parameter " + std::to_string(i) + " of '" +
                    original_.substr(0, 60) + "': no such parameter";
    }
    return *this;
  }
  Param& p = params_[static_cast<size_t>(slot_of_[static_cast<size_t>(i)])];
  p.type = type;
  p.binary = binary;
  p.null = null;
  p.value = std::move(value);
  return *this;
}

Statement& PgStatement::Bind(int i, int64_t v) { return Set(i, kInt8, false, std::to_string(v)); }

Statement& PgStatement::Bind(int i, double v) {
  if (std::isnan(v)) return Set(i, kFloat8, false, "NaN");
  if (std::isinf(v)) return Set(i, kFloat8, false, v > 0 ? "Infinity" : "-Infinity");
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);  // shortest exact form
  return Set(i, kFloat8, false, std::string(buf, res.ptr));
}

Statement& PgStatement::Bind(int i, std::string_view v) { return Set(i, 0, false, std::string(v)); }

Statement& PgStatement::BindBlob(int i, const void* data, size_t n) {
  return Set(i, kBytea, true, std::string(static_cast<const char*>(data), n));
}

Statement& PgStatement::BindNull(int i) { return Set(i, 0, false, {}, true); }

Status PgStatement::Execute() {
  if (!bind_error_.empty()) return Status::Internal(bind_error_);
  std::vector<Oid> types(params_.size());
  std::vector<const char*> values(params_.size());
  std::vector<int> lengths(params_.size()), formats(params_.size());
  for (size_t i = 0; i < params_.size(); ++i) {
    const Param& p = params_[i];
    types[i] = p.type;
    values[i] = p.null ? nullptr : p.value.data();
    lengths[i] = static_cast<int>(p.value.size());
    formats[i] = p.binary ? 1 : 0;
  }
  HIMM_ASSIGN_OR_RETURN(std::string name, conn_->Prepared(sql_, types));
  result_ = PQexecPrepared(conn_->raw(), name.c_str(), static_cast<int>(params_.size()),
                           values.data(), lengths.data(), formats.data(), 1);
  const ExecStatusType st = PQresultStatus(result_);
  if (result_ == nullptr || (st != PGRES_TUPLES_OK && st != PGRES_COMMAND_OK)) {
    Status err = conn_->ErrorOf(result_, "step '" + original_.substr(0, 60) + "'");
    PQclear(result_);
    result_ = nullptr;
    return err;
  }
  const char* n = PQcmdTuples(result_);
  conn_->set_changes(n != nullptr && *n != '\0' ? std::atoll(n) : 0);
  return Status::Ok();
}

Result<bool> PgStatement::Step() {
  if (result_ == nullptr) HIMM_RETURN_IF_ERROR(Execute());
  ++row_;
  return row_ < PQntuples(result_);
}

std::string_view PgStatement::Raw(int col) const {
  if (result_ == nullptr || row_ < 0 || row_ >= PQntuples(result_) || col < 0 ||
      col >= PQnfields(result_) || PQgetisnull(result_, row_, col)) {
    return {};
  }
  return {PQgetvalue(result_, row_, col), static_cast<size_t>(PQgetlength(result_, row_, col))};
}

bool PgStatement::IsNull(int col) const {
  return result_ == nullptr || row_ < 0 || row_ >= PQntuples(result_) || col < 0 ||
         col >= PQnfields(result_) || PQgetisnull(result_, row_, col) != 0;
}

int64_t PgStatement::Int(int col) const {
  const std::string_view b = Raw(col);
  if (b.empty()) return 0;
  switch (PQftype(result_, col)) {
    case kInt8:
      return b.size() == 8 ? static_cast<int64_t>(Be64(b.data())) : 0;
    case kInt4:
    case kOid:
      return b.size() == 4
                 ? (PQftype(result_, col) == kOid ? int64_t{Be32(b.data())}
                                                  : int64_t{static_cast<int32_t>(Be32(b.data()))})
                 : 0;
    case kInt2:
      return b.size() == 2 ? int64_t{static_cast<int16_t>(Be16(b.data()))} : 0;
    case kBool:
      return b[0] != 0 ? 1 : 0;
    case kNumeric:
      return DecodeNumeric(b).integer;
    case kFloat4:
    case kFloat8: {
      const double v = Real(col);
      return std::isfinite(v) ? static_cast<int64_t>(v) : 0;
    }
    default: {
      int64_t v = 0;
      std::from_chars(b.data(), b.data() + b.size(), v);
      return v;
    }
  }
}

double PgStatement::Real(int col) const {
  const std::string_view b = Raw(col);
  if (b.empty()) return 0;
  switch (PQftype(result_, col)) {
    case kFloat8: {
      if (b.size() != 8) return 0;
      const uint64_t bits = Be64(b.data());
      double v;
      std::memcpy(&v, &bits, 8);
      return v;
    }
    case kFloat4: {
      if (b.size() != 4) return 0;
      const uint32_t bits = Be32(b.data());
      float v;
      std::memcpy(&v, &bits, 4);
      return v;
    }
    case kNumeric:
      return DecodeNumeric(b).real;
    case kInt8:
    case kInt4:
    case kInt2:
    case kBool:
    case kOid:
      return static_cast<double>(Int(col));
    default: {
      double v = 0;
      std::from_chars(b.data(), b.data() + b.size(), v);
      return v;
    }
  }
}

std::string PgStatement::Text(int col) const {
  if (IsNull(col)) return {};
  switch (PQftype(result_, col)) {
    case kText:
    case kVarchar:
    case kBpchar:
    case kName:
    case kUnknown:
    case kJson:
    case kBytea:
      return std::string(Raw(col));
    case kFloat4:
    case kFloat8:
    case kNumeric:
      return std::to_string(Real(col));
    default:
      return std::to_string(Int(col));
  }
}

std::vector<uint8_t> PgStatement::Blob(int col) const {
  const std::string_view b = Raw(col);
  return {reinterpret_cast<const uint8_t*>(b.data()),
          reinterpret_cast<const uint8_t*>(b.data()) + b.size()};
}

void PgStatement::Reset() {
  PQclear(result_);
  result_ = nullptr;
  row_ = -1;
  bind_error_.clear();
  for (Param& p : params_) p = Param{};
}

}  // namespace himm::server
