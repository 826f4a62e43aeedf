// The codec of every service (himm/wire/services.h): domain Query <-> wire request and domain
// Reply <-> wire response, made from each row's spec (himm/common/services.h): In and Flat
// move the fields one by one (field_codec.h: a field the wire leaves 0 or empty keeps the
// domain struct's default), Custom ones are written here. Requests are validated further by
// the service (himm/common/validation.h).

#include <algorithm>
#include <utility>

#include "field_codec.h"
#include "himm/wire/convert.h"
#include "himm/wire/services.h"

namespace himm::wire {

namespace {

// The hand-written conversions of the rows whose spec is Custom.
template <class Svc>
struct Custom;

// The domain default for a field the wire leaves 0 ("unset").
template <typename T>
T OrDefault(T wire, T fallback) {
  return wire == T{} ? fallback : wire;
}

// GetMap: the map request's options and the view's origin are flat on the wire.
template <>
struct Custom<GetMapService> {
  using Request = GetMapService::Request;
  using Response = GetMapService::Response;
  static void Encode(const MapQuery& in, Request* out);
  static Result<MapQuery> Decode(const Request& in);
  static void Encode(MapView in, Response* out);
  static Result<MapView> Decode(Response in);
};

void Custom<GetMapService>::Encode(const MapQuery& in, Request* out) {
  out->episode_id(in.episode_id);
  out->include_grid(in.options.include_grid);
  out->include_png(in.options.include_png);
  out->pixels_per_cell(static_cast<uint32_t>(std::max(0, in.options.pixels_per_cell)));
  out->draw_frontiers(in.options.draw_frontiers);
  ToWireAll(in.options.highlight, &out->highlight());
  ToWireAll(in.options.marks, &out->marks());
}
Result<MapQuery> Custom<GetMapService>::Decode(const Request& in) {
  MapQuery q;
  q.episode_id = in.episode_id();
  q.options.include_grid = in.include_grid();
  q.options.include_png = in.include_png();
  const uint32_t pixels = std::min<uint32_t>(in.pixels_per_cell(), kMaxPixelsPerCell);
  q.options.pixels_per_cell = OrDefault(static_cast<int>(pixels), MapRequest{}.pixels_per_cell);
  q.options.draw_frontiers = in.draw_frontiers();
  HIMM_ASSIGN_OR_RETURN(q.options.highlight, FromWireAll(in.highlight()));
  HIMM_ASSIGN_OR_RETURN(q.options.marks, FromWireAll(in.marks()));
  return q;
}
void Custom<GetMapService>::Encode(MapView in, Response* out) {
  out->cell_size(in.cell_size);
  out->origin_x(in.origin.x());
  out->origin_y(in.origin.y());
  out->width(in.width);
  out->height(in.height);
  out->cells(std::move(in.cells));
  out->explored(std::move(in.explored));
  ToWireAll(in.frontiers, &out->frontiers());
  out->observations(in.observations);
  out->png(std::move(in.png));
  out->png_pixels_per_cell(in.png_pixels_per_cell);
}
Result<MapView> Custom<GetMapService>::Decode(Response in) {
  MapView v;
  v.cell_size = in.cell_size();
  v.origin = {in.origin_x(), in.origin_y()};
  v.width = in.width();
  v.height = in.height();
  v.cells = std::move(in.cells());
  v.explored = std::move(in.explored());
  HIMM_ASSIGN_OR_RETURN(v.frontiers, FromWireAll(in.frontiers()));
  v.observations = in.observations();
  v.png = std::move(in.png());
  v.png_pixels_per_cell = in.png_pixels_per_cell();
  return v;
}

// QueryRules: each scored rule is a rule and a similarity, in two parallel sequences.
template <>
struct Custom<QueryRulesService> {
  using Response = QueryRulesService::Response;
  static void Encode(RuleQueryResult in, Response* out);
  static Result<RuleQueryResult> Decode(Response in);
};

void Custom<QueryRulesService>::Encode(RuleQueryResult in, Response* out) {
  out->rules().resize(in.rules.size());
  out->similarities().resize(in.rules.size());
  for (size_t i = 0; i < in.rules.size(); ++i) {
    ToWire(in.rules[i].rule, &out->rules()[i]);
    out->similarities()[i] = in.rules[i].similarity;
  }
  out->prompt(std::move(in.prompt));
}
Result<RuleQueryResult> Custom<QueryRulesService>::Decode(Response in) {
  if (in.similarities().size() != in.rules().size()) {
    return Status::DataLoss("query_rules reply has " + std::to_string(in.rules().size()) +
                            " rules but " + std::to_string(in.similarities().size()) +
                            " similarities");
  }
  HIMM_ASSIGN_OR_RETURN(Rules rules, FromWireAll(in.rules()));
  RuleQueryResult r;
  for (size_t i = 0; i < rules.size(); ++i) {
    r.rules.push_back({std::move(rules[i]), in.similarities()[i]});
  }
  r.prompt = std::move(in.prompt());
  return r;
}

template <class Svc, class Member, class Value>
void EncodeWith(const InMember<Member>& codec, Value&& in, auto* out) {
  fields::ToMember(std::forward<Value>(in), codec.member(*out));
}
template <class Svc, class Value>
void EncodeWith(FlatFields, Value&& in, auto* out) {
  fields::StructToWire(std::forward<Value>(in), *out);
}
template <class Svc, class Value>
void EncodeWith(CustomCodec, Value&& in, auto* out) {
  Custom<Svc>::Encode(std::forward<Value>(in), out);
}

template <class Value, class Svc, class Member, class Msg>
Result<Value> DecodeWith(const InMember<Member>& codec, Msg&& in) {
  Value value{};
  HIMM_RETURN_IF_ERROR(fields::FromMember(fields::PartOf<Msg>(codec.member(in)), value));
  return value;
}
template <class Value, class Svc, class Msg>
Result<Value> DecodeWith(FlatFields, Msg&& in) {
  Value value{};
  HIMM_RETURN_IF_ERROR(fields::StructFromWire(std::forward<Msg>(in), value));
  return value;
}
template <class Value, class Svc, class Msg>
Result<Value> DecodeWith(CustomCodec, Msg&& in) {
  return Custom<Svc>::Decode(std::forward<Msg>(in));
}

}  // namespace

#define HIMM_DEFINE_CODEC(Name, ...)                                           \
  void Name##Service::Encode(const Query& in, Request* out) {                  \
    wire::EncodeWith<Name##Service>(kQueryCodec, in, out);                     \
  }                                                                            \
  Result<Name##Service::Query> Name##Service::Decode(const Request& in) {      \
    return wire::DecodeWith<Query, Name##Service>(kQueryCodec, in);            \
  }                                                                            \
  void Name##Service::Encode(Reply in, Response* out) {                        \
    wire::EncodeWith<Name##Service>(kReplyCodec, std::move(in), out);          \
  }                                                                            \
  Result<Name##Service::Reply> Name##Service::Decode(Response in) {            \
    return wire::DecodeWith<Reply, Name##Service>(kReplyCodec, std::move(in)); \
  }
HIMM_SERVICES(HIMM_DEFINE_CODEC)
#undef HIMM_DEFINE_CODEC

}  // namespace himm::wire
