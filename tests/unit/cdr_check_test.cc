// The CDR check: its tables agree with the code fastddsgen generates from the same IDL, it
// accepts every well-formed sample, and it refuses each malformed one that made Fast CDR
// throw or over-allocate, before anything is decoded.

#include "himm/wire/cdr_check.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>

#include "cdr_samples.h"
#include "himm/wire/actions.h"
#include "himm/wire/checked_type.h"
#include "himm/wire/rmw_samples.h"
#include "himm/wire/services.h"
#include "himm_msgs/msg/EventsPubSubTypes.h"

namespace himm::wire {
namespace cdr_check_test {
namespace {

using himm::testing::AllServiceTypes;
using himm::testing::DecodeAndEncode;
using himm::testing::RandomCdr;

const CdrStruct& Schema(std::string_view name) {
  const CdrStruct* s = FindCdrStruct(name);
  EXPECT_NE(s, nullptr) << name;
  static const CdrStruct kNone{"none", 0, 0, 0};
  return s == nullptr ? kNone : *s;
}

std::vector<uint8_t> Serialize(auto& type, auto& msg) {
  auto bytes = himm::testing::EncodeSample(type, msg);
  EXPECT_FALSE(bytes.empty());
  return bytes;
}

void PutU32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
}

TEST(CdrCheckTest, EveryServiceTypeHasALayout) {
  for (const auto& type : AllServiceTypes()) {
    EXPECT_NE(FindCdrStruct(type->getName()), nullptr) << type->getName();
  }
  EXPECT_EQ(FindCdrStruct("himm_msgs::srv::Recall_Request"),
            FindCdrStruct("himm_msgs::srv::dds_::Recall_Request_"));
  EXPECT_EQ(FindCdrStruct("himm_msgs::srv::NoSuch_Request"), nullptr);
  EXPECT_GE(CdrStructs().size(), 36u + 20u);
}

// Random samples written from the tables decode with the generated code and encode back to
// the same bytes: the tables describe exactly what fastddsgen generated, field by field.
TEST(CdrCheckTest, TablesAgreeWithTheGeneratedCode) {
  std::mt19937 rng(7);
  int round_trips = 0;
  for (const auto& type : AllServiceTypes()) {
    const CdrStruct& schema = Schema(type->getName());
    for (int i = 0; i < 40; ++i) {
      const uint32_t seed = rng();
      std::mt19937 a(seed), b(seed);
      const auto little = RandomCdr(schema, a, true);
      const auto big = RandomCdr(schema, b, false);
      ASSERT_TRUE(CheckCdr(schema, little).ok())
          << schema.name << ": " << CheckCdr(schema, little).ToString();
      ASSERT_TRUE(CheckCdr(schema, big).ok()) << CheckCdr(schema, big).ToString();
      std::vector<uint8_t> again_le, again_be;
      ASSERT_TRUE(DecodeAndEncode(*type, little, &again_le)) << schema.name;
      ASSERT_TRUE(DecodeAndEncode(*type, big, &again_be)) << schema.name;
      // The generated code writes little endian; a writer may pad the end to four bytes.
      EXPECT_EQ(again_le, little) << schema.name << " sample " << i;
      EXPECT_EQ(again_be, little) << schema.name << " (big endian) sample " << i;
      ++round_trips;
    }
  }
  const size_t types = 2 * std::tuple_size_v<wire::AllServices> +
                       5 * std::tuple_size_v<wire::AllActions> + 3;  // + cancel, status
  EXPECT_EQ(AllServiceTypes().size(), types);
  EXPECT_EQ(round_trips, static_cast<int>(types) * 40);
}

// A fixed array (an action's goal id, uint8[16]) has no length on the wire: its elements
// follow one another, every one of them must be there, and the check says which is missing.
TEST(CdrCheckTest, FixedArraysAreTheirElementsWithNoLength) {
  DistillRulesAction::GetResultRequestType type;
  DistillRulesAction::GetResultRequest req;
  for (uint8_t i = 0; i < 16; ++i) req.goal_id().uuid()[i] = static_cast<uint8_t>(0xa0 + i);
  auto b = Serialize(type, req);
  ASSERT_EQ(b.size(), 4u + 16u) << "no length before the 16 bytes";
  EXPECT_EQ(b[4], 0xa0);
  EXPECT_EQ(b[19], 0xaf);
  const CdrStruct& schema = Schema(type.getName());
  EXPECT_TRUE(CheckCdr(schema, b).ok()) << CheckCdr(schema, b).ToString();
  b.pop_back();
  const Status st = CheckCdr(schema, b);
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(st.message().find("goal_id.uuid[15]"), std::string::npos) << st.message();
  // An int8 field (the goal status) is one byte like uint8.
  DistillRulesAction::GetResultResponseType reply_type;
  DistillRulesAction::GetResultResponse reply;
  reply.status(static_cast<int8_t>(GoalState::kCanceled));
  EXPECT_TRUE(CheckCdr(Schema(reply_type.getName()), Serialize(reply_type, reply)).ok());
}

TEST(CdrCheckTest, AcceptsWhatTheGeneratedCodeWrites) {
  himm_msgs::srv::IngestObservation_RequestPubSubType type;
  himm_msgs::srv::IngestObservation_Request req;
  req.header().client_id("cl-1");
  req.observation().episode_id("ep-1");
  req.observation().regions().resize(3);
  req.observation().regions()[1].box_3d().resize(1);
  req.observation().rgb().data().assign(1000, 7);
  EXPECT_TRUE(CheckCdr(Schema(type.getName()), Serialize(type, req)).ok());
}

class MalformedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    himm_msgs::srv::ServerStatus_Request req;
    req.header().client_id("cl-x");
    req.header().request_id(9);
    req.check_integrity(true);
    status_bytes_ = Serialize(status_type_, req);
  }
  Status CheckStatusRequest(const std::vector<uint8_t>& b) {
    return CheckCdr(Schema(status_type_.getName()), b);
  }
  himm_msgs::srv::ServerStatus_RequestPubSubType status_type_;
  std::vector<uint8_t> status_bytes_;
};

TEST_F(MalformedTest, BooleanByteOtherThanZeroOrOne) {
  // The 33-byte request: header {client_id, request_id, deadline_ms}, then the boolean.
  auto b = status_bytes_;
  ASSERT_EQ(b.size(), 33u);
  ASSERT_EQ(b.back(), 1);
  b.back() = 2;
  const Status st = CheckStatusRequest(b);
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(st.message().find("check_integrity: boolean byte is 2"), std::string::npos)
      << st.message();
}

TEST_F(MalformedTest, EncapsulationKinds) {
  for (auto [b0, b1] : {std::pair{1, 1}, {0xff, 0}, {0, 7}, {0, 0x10}, {0, 2}, {0, 3}}) {
    auto b = status_bytes_;
    b[0] = static_cast<uint8_t>(b0);
    b[1] = static_cast<uint8_t>(b1);
    const Status st = CheckStatusRequest(b);
    EXPECT_EQ(st.code(), Code::kInvalidArgument) << b0 << " " << b1;
    EXPECT_NE(st.message().find("encapsulation kind"), std::string::npos) << st.message();
  }
  EXPECT_EQ(CheckStatusRequest({0, 1}).code(), Code::kInvalidArgument);
}

TEST_F(MalformedTest, TruncatedAnywhere) {
  for (size_t n = 0; n < status_bytes_.size(); ++n) {
    std::vector<uint8_t> b(status_bytes_.begin(), status_bytes_.begin() + static_cast<long>(n));
    EXPECT_FALSE(CheckStatusRequest(b).ok()) << n;
  }
  EXPECT_TRUE(CheckStatusRequest(status_bytes_).ok());
}

TEST_F(MalformedTest, StringsMustEndInTheirOnlyNul) {
  // client_id "cl-x": length 5 at byte 4, characters from byte 8.
  auto no_nul = status_bytes_;
  no_nul[12] = 'y';
  EXPECT_NE(CheckStatusRequest(no_nul).message().find("not NUL-terminated"), std::string::npos);
  auto inner_nul = status_bytes_;
  inner_nul[9] = 0;
  const Status st = CheckStatusRequest(inner_nul);
  EXPECT_NE(st.message().find("header.client_id: string holds a NUL"), std::string::npos)
      << st.message();
  auto long_string = status_bytes_;
  PutU32(long_string, 4, 1u << 30);
  EXPECT_EQ(CheckStatusRequest(long_string).code(), Code::kInvalidArgument);
}

// An ImportRules request whose rule said "when" with the bytes ff fe was stored, and from
// then on no read of the rules could parse them: text is UTF-8 where it is decoded.
TEST(CdrCheckTest, TextMustBeUtf8) {
  himm_msgs::srv::ImportRules_RequestPubSubType type;
  himm_msgs::srv::ImportRules_Request req;
  req.header().client_id("cl-x");
  req.header().request_id(3);
  req.rules().resize(2);
  req.rules()[1].when("see a \xff\xfe sofa");
  req.rules()[1].then("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\xa4\x96");  // two- to four-byte forms
  const Status st = CheckCdr(Schema(type.getName()), Serialize(type, req));
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(st.message().find("field rules[1].when: text is not UTF-8 (byte 0xff at offset 6"),
            std::string::npos)
      << st.message();
  req.rules()[1].when("a sofa");
  EXPECT_TRUE(CheckCdr(Schema(type.getName()), Serialize(type, req)).ok());
  // Overlong forms, surrogates, code points past U+10FFFF and cut sequences are not UTF-8.
  for (const char* bad :
       {"\xc0\xaf", "\xe0\x80\xaf", "\xed\xa0\x80", "\xf4\x90\x80\x80", "ok\xe2\x82", "\x80"}) {
    req.rules()[1].then(bad);
    EXPECT_FALSE(CheckCdr(Schema(type.getName()), Serialize(type, req)).ok()) << bad;
  }
}

// A regions sequence whose declared length equals the bytes that follow passes Fast CDR's
// own length check and then allocates every element at its C++ size.
TEST(CdrCheckTest, SequenceLengthsAreHeldAgainstTheBytesLeft) {
  himm_msgs::srv::IngestObservation_RequestPubSubType type;
  himm_msgs::srv::IngestObservation_Request req;
  req.header().client_id("cl-1");
  req.observation().regions().resize(1);
  auto b = Serialize(type, req);
  // Find the regions count: the one-region sample differs from a zero-region one there.
  req.observation().regions().clear();
  const auto empty = Serialize(type, req);
  size_t at = 0;
  while (at < empty.size() && b[at] == empty[at]) ++at;
  ASSERT_LT(at, empty.size());
  at &= ~size_t{3};
  b.resize(b.size() + (1u << 20), 0);
  PutU32(b, at, static_cast<uint32_t>(b.size() - at - 4));
  const Status st = CheckCdr(Schema(type.getName()), b);
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(st.message().find("observation.regions: sequence claims"), std::string::npos)
      << st.message();
}

TEST(CdrCheckTest, DecodedSizeIsBoundedByTheSampleSize) {
  // 200k empty strings in sequence<string> relative_objects: 4 bytes each on the wire, 32
  // each decoded. Allowed only with a decoded budget to match.
  himm_msgs::srv::Decompose_ResponsePubSubType type;
  himm_msgs::srv::Decompose_Response rep;
  rep.decomposition().relative_objects().assign(200000, "");
  const auto b = Serialize(type, rep);
  const CdrStruct& schema = Schema(type.getName());
  EXPECT_TRUE(CheckCdr(schema, b).ok()) << CheckCdr(schema, b).ToString();
  CdrLimits tight;
  tight.max_decoded_bytes = 1u << 20;
  EXPECT_EQ(CheckCdr(schema, b, tight).code(), Code::kResourceExhausted);
  CdrLimits small;
  small.max_bytes = b.size() - 1;
  EXPECT_EQ(CheckCdr(schema, b, small).code(), Code::kResourceExhausted);
}

TEST(CdrCheckTest, BoundedSequencesKeepTheirBound) {
  himm_msgs::srv::Recall_RequestPubSubType type;
  himm_msgs::srv::Recall_Request req;
  req.pose().resize(2);  // sequence<Pose, 1>
  const Status st = CheckCdr(Schema(type.getName()), Serialize(type, req));
  EXPECT_EQ(st.code(), Code::kInvalidArgument);
  EXPECT_NE(st.message().find("pose: sequence of 2 elements, over its bound of 1"),
            std::string::npos)
      << st.message();
}

// Whatever the check lets through, the generated code decodes without throwing: random
// bytes and random mutations of well-formed samples of every type.
TEST(CdrCheckTest, NothingItAcceptsMakesTheGeneratedCodeThrow) {
  std::mt19937 rng(11);
  int accepted = 0, refused = 0;
  for (const auto& type : AllServiceTypes()) {
    const CdrStruct& schema = Schema(type->getName());
    for (int i = 0; i < 300; ++i) {
      std::vector<uint8_t> b = RandomCdr(schema, rng, (rng() & 1) != 0, 4);
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int f = 0; f < flips; ++f) {
        switch (rng() % 3) {
          case 0:
            if (!b.empty()) b[rng() % b.size()] = static_cast<uint8_t>(rng());
            break;
          case 1:
            b.resize(rng() % (b.size() + 1));
            break;
          default:
            if (b.size() >= 8) PutU32(b, 4 + (rng() % (b.size() - 7)) / 4 * 4, rng());
        }
      }
      if (CheckCdr(schema, b).ok()) {
        std::vector<uint8_t> again;
        EXPECT_TRUE(DecodeAndEncode(*type, b, &again)) << schema.name << " sample " << i;
        ++accepted;
      } else {
        ++refused;
      }
    }
  }
  EXPECT_GT(accepted, 1000);
  EXPECT_GT(refused, 1000);
}

// The type support used by himmd and the client: a broken body with a readable header is
// delivered with its header only and the error; a broken header is dropped.
TEST(CheckedTypeTest, SalvagesTheHeaderAndReportsTheError) {
  using Type = CheckedType<himm_msgs::srv::ServerStatus_Request,
                           himm_msgs::srv::ServerStatus_RequestPubSubType>;
  int dropped = 0;
  Type type(CdrLimits{}, [&dropped](const Status&) { ++dropped; });
  himm_msgs::srv::ServerStatus_Request req;
  req.header().client_id("cl-7");
  req.header().request_id(42);
  auto bytes = Serialize(type, req);
  bytes.back() = 2;  // check_integrity
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(bytes.size()));
  std::memcpy(payload.data, bytes.data(), bytes.size());
  payload.length = static_cast<uint32_t>(bytes.size());
  himm_msgs::srv::ServerStatus_Request out;
  ASSERT_TRUE(type.deserialize(&payload, &out));
  EXPECT_EQ(out.header().client_id(), "cl-7");
  EXPECT_EQ(out.header().request_id(), 42u);
  const Status error = TakeDecodeError();
  EXPECT_EQ(error.code(), Code::kInvalidArgument);
  EXPECT_TRUE(TakeDecodeError().ok()) << "taking the error clears it";
  EXPECT_EQ(dropped, 0);

  payload.data[0] = 0x07;  // the encapsulation: nothing can be read
  EXPECT_FALSE(type.deserialize(&payload, &out));
  EXPECT_EQ(dropped, 1);
  EXPECT_EQ(out.header().client_id(), "");
}

// Change events have no header: a sample is delivered whole or dropped. One claiming 2^31
// rule ids in a few bytes is dropped before Fast CDR would allocate for them.
TEST(CheckedTypeTest, DropsABrokenChangeEventWhole) {
  using Type = CheckedType<himm_msgs::msg::MemoryEvent, himm_msgs::msg::MemoryEventPubSubType>;
  int dropped = 0;
  Type type(CdrLimits{}, [&dropped](const Status&) { ++dropped; });
  himm_msgs::msg::MemoryEvent event;
  event.seq(7);
  event.kind("rules_added");
  event.rule_ids({"r-1"});
  auto bytes = Serialize(type, event);
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(bytes.size()));
  std::memcpy(payload.data, bytes.data(), bytes.size());
  payload.length = static_cast<uint32_t>(bytes.size());
  himm_msgs::msg::MemoryEvent out;
  ASSERT_TRUE(type.deserialize(&payload, &out));
  EXPECT_EQ(out.seq(), 7u);
  EXPECT_EQ(out.rule_ids(), std::vector<std::string>{"r-1"});

  // After the encapsulation (4), seq and two int64s (24), "rules_added" (4 + 12) and three
  // empty strings (4 + 1, each padded to 4): the rule_ids count, little-endian 1.
  constexpr size_t kCountAt = 4 + 24 + 16 + 3 * 8;
  ASSERT_GT(bytes.size(), kCountAt + 4);
  ASSERT_EQ(bytes[kCountAt], 1);
  bytes[kCountAt] = 0;
  bytes[kCountAt + 3] = 0x80;
  std::memcpy(payload.data, bytes.data(), bytes.size());
  EXPECT_FALSE(type.deserialize(&payload, &out));
  EXPECT_EQ(dropped, 1);
  EXPECT_TRUE(out.rule_ids().empty());
}

// rmw_cyclonedds_cpp's layout: {guid, seq} between the encapsulation and the message. A
// request in it decodes to the same message with the header taken out; the reply gets the
// header back in front, in the reply's byte order, and is otherwise the plain serialisation.
TEST(RmwSamplesTest, TheRmwCycloneddsHeaderIsTakenOffRequestsAndPutBackOnReplies) {
  using Req = himm_msgs::srv::ServerStatus_Request;
  using Rep = himm_msgs::srv::ServerStatus_Response;
  himm_msgs::srv::ServerStatus_RequestPubSubType plain_req;
  Req req;
  req.header().client_id("ros-node-1");
  req.header().request_id(9);
  req.check_integrity(true);
  const auto plain = Serialize(plain_req, req);
  ASSERT_EQ(plain[1], 1) << "little-endian CDR";
  const RmwCycloneHeader header{0x1122334455667788ull, 42};
  std::vector<uint8_t> wrapped(plain.begin(), plain.begin() + 4);
  for (int i = 0; i < 8; ++i) wrapped.push_back(static_cast<uint8_t>(header.guid >> (8 * i)));
  for (int i = 0; i < 8; ++i) wrapped.push_back(static_cast<uint8_t>(header.seq >> (8 * i)));
  wrapped.insert(wrapped.end(), plain.begin() + 4, plain.end());

  RequestType<Req, himm_msgs::srv::ServerStatus_RequestPubSubType> type(CdrLimits{});
  struct Taken {
    bool delivered;
    RequestSample<Req> sample;
    Status error;
  };
  auto take = [&](const std::vector<uint8_t>& bytes, bool strip) {
    eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(bytes.size()));
    std::memcpy(payload.data, bytes.data(), bytes.size());
    payload.length = static_cast<uint32_t>(bytes.size());
    Taken t{false, {}, Status::Ok()};
    t.sample.strip = strip;
    t.delivered = type.deserialize(&payload, &t.sample);
    t.error = TakeDecodeError();
    return t;
  };
  const Taken stripped = take(wrapped, true);
  ASSERT_TRUE(stripped.delivered);
  EXPECT_TRUE(stripped.error.ok()) << stripped.error.ToString();
  EXPECT_EQ(stripped.sample.msg, req);
  ASSERT_TRUE(stripped.sample.header.has_value());
  EXPECT_EQ(*stripped.sample.header, header);
  // The same bytes read as a plain request: the header is the guid's bytes, no client_id can
  // be read from it, so the sample is dropped (there is no one to answer).
  EXPECT_FALSE(take(wrapped, false).delivered);
  // A plain request read plainly has no header.
  const Taken same = take(plain, false);
  ASSERT_TRUE(same.delivered);
  EXPECT_TRUE(same.error.ok());
  EXPECT_EQ(same.sample.msg, req);
  EXPECT_FALSE(same.sample.header.has_value());

  Rep rep;
  rep.header().client_id("ros-node-1");
  rep.header().request_id(9);
  rep.version("0.1.0");
  himm_msgs::srv::ServerStatus_ResponsePubSubType plain_rep;
  const auto expected_body = Serialize(plain_rep, rep);
  ReplyType<Rep, himm_msgs::srv::ServerStatus_ResponsePubSubType> reply_type;
  for (const bool with_header : {false, true}) {
    ReplySample<Rep> out{&rep, with_header ? std::optional(header) : std::nullopt};
    eprosima::fastrtps::rtps::SerializedPayload_t payload(
        reply_type.getSerializedSizeProvider(&out)());
    ASSERT_TRUE(reply_type.serialize(&out, &payload));
    std::vector<uint8_t> got(payload.data, payload.data + payload.length);
    if (!with_header) {
      EXPECT_EQ(got, expected_body);
      continue;
    }
    ASSERT_EQ(got.size(), expected_body.size() + RmwCycloneHeader::kBytes);
    EXPECT_EQ(internal::ReadRmwHeader(got.data()), header);
    EXPECT_TRUE(std::equal(got.begin(), got.begin() + 4, expected_body.begin()));
    EXPECT_TRUE(std::equal(got.begin() + 20, got.end(), expected_body.begin() + 4));
  }
}

TEST(RmwSamplesTest, OnlyTheClientidAnnouncementMarksAnRmwCycloneddsClient) {
  auto is = [](std::string_view s) {
    return IsRmwCycloneClient({reinterpret_cast<const uint8_t*>(s.data()), s.size()});
  };
  EXPECT_TRUE(is("clientid=01.0f.2a.00.00.00.00.00.00.00.00.00.00.00.00.00;"));
  EXPECT_TRUE(is("typehash=RIHS01_ab;clientid=01.02;"));
  EXPECT_FALSE(is("serviceid=01.02;"));
  EXPECT_FALSE(is(""));
  EXPECT_FALSE(is("enclave=/himm;"));
}

}  // namespace
}  // namespace cdr_check_test
}  // namespace himm::wire
