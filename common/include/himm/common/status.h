#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace himm {

// Error codes shared by the whole code base and carried on the wire as ReplyStatus.code.
// The numbering follows gRPC's canonical codes so that operators recognise them.
enum class Code : int32_t {
  kOk = 0,
  kCancelled = 1,
  kUnknown = 2,
  kInvalidArgument = 3,
  kDeadlineExceeded = 4,
  kNotFound = 5,
  kAlreadyExists = 6,
  kPermissionDenied = 7,    // the caller's identity may not do this (DDS Security)
  kResourceExhausted = 8,   // server busy or payload over a limit
  kFailedPrecondition = 9,  // e.g. ingest into an ended episode
  kAborted = 10,
  kOutOfRange = 11,
  kUnimplemented = 12,
  kInternal = 13,
  kUnavailable = 14,  // server not reachable or shutting down
  kDataLoss = 15,
};

// Name of a code as printed in logs and by himmctl ("INVALID_ARGUMENT").
std::string_view CodeName(Code code);

// Result of an operation: OK, or a code with a message a person can act on.
// Thread-compatible value type.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Code code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return {}; }
  static Status InvalidArgument(std::string m) { return {Code::kInvalidArgument, std::move(m)}; }
  static Status NotFound(std::string m) { return {Code::kNotFound, std::move(m)}; }
  static Status AlreadyExists(std::string m) { return {Code::kAlreadyExists, std::move(m)}; }
  static Status FailedPrecondition(std::string m) {
    return {Code::kFailedPrecondition, std::move(m)};
  }
  static Status ResourceExhausted(std::string m) {
    return {Code::kResourceExhausted, std::move(m)};
  }
  static Status DeadlineExceeded(std::string m) { return {Code::kDeadlineExceeded, std::move(m)}; }
  static Status Unavailable(std::string m) { return {Code::kUnavailable, std::move(m)}; }
  static Status PermissionDenied(std::string m) { return {Code::kPermissionDenied, std::move(m)}; }
  static Status Internal(std::string m) { return {Code::kInternal, std::move(m)}; }
  static Status DataLoss(std::string m) { return {Code::kDataLoss, std::move(m)}; }

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }

  bool IsNotFound() const { return code_ == Code::kNotFound; }
  bool IsInvalidArgument() const { return code_ == Code::kInvalidArgument; }

  bool operator==(const Status&) const = default;

  // "INVALID_ARGUMENT: pose.position.x is NaN", or "OK".
  std::string ToString() const;

  // Returns a copy whose message is prefixed with `context: `.
  Status WithContext(std::string_view context) const;

 private:
  Code code_ = Code::kOk;
  std::string message_;
};

// A value or the Status explaining why there is none. Built from a Status, that Status must
// be an error: an OK Status without a value becomes INTERNAL, so that the mistake reaches
// the caller as an error instead of as a value nobody set. value() on an error throws
// BadResultAccess with the error (the service edge answers INTERNAL; nothing reads garbage).
class BadResultAccess : public std::logic_error {
 public:
  explicit BadResultAccess(const Status& s)
      : std::logic_error("value() of a failed Result: " + s.ToString()) {}
};

template <typename T>
class [[nodiscard]] Result {
 public:
  // NOLINTNEXTLINE(google-explicit-constructor)
  Result(T value) : value_(std::move(value)), status_(Status::Ok()) {}
  // NOLINTNEXTLINE(google-explicit-constructor)
  Result(Status status)
      : status_(status.ok() ? Status::Internal("a Result was built from an OK status and no value")
                            : std::move(status)) {}

  bool ok() const { return value_.has_value(); }
  // OK when there is a value.
  const Status& status() const { return status_; }
  T& value() & { return Checked(), *value_; }
  const T& value() const& { return Checked(), *value_; }
  T&& value() && { return Checked(), std::move(*value_); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  void Checked() const {
    if (!value_) throw BadResultAccess(status_);
  }

  std::optional<T> value_;
  Status status_;
};

}  // namespace himm

// Returns early from the enclosing function when `expr` yields a non-OK Status.
#define HIMM_RETURN_IF_ERROR(expr)               \
  do {                                           \
    ::himm::Status himm_status_ = (expr);        \
    if (!himm_status_.ok()) return himm_status_; \
  } while (0)

#define HIMM_CONCAT_INNER(a, b) a##b
#define HIMM_CONCAT(a, b) HIMM_CONCAT_INNER(a, b)
#define HIMM_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                               \
  if (!tmp.ok()) return tmp.status();              \
  lhs = std::move(tmp).value()

// `HIMM_ASSIGN_OR_RETURN(auto x, Foo());` assigns Foo()'s value or returns its Status.
#define HIMM_ASSIGN_OR_RETURN(lhs, expr) \
  HIMM_ASSIGN_OR_RETURN_IMPL(HIMM_CONCAT(himm_result_, __LINE__), lhs, expr)
