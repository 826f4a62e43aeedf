// himm-rmw-fastrtps-client: calls himmd as a ROS 2 node on rmw_fastrtps_cpp does
// (rmw_fastrtps_shared_cpp/src/rmw_request.cpp and rmw_response.cpp): the service's message
// alone in each sample, the request written with its related sample identity's writer GUID
// set to the client's reply reader, and a reply taken as this client's when its related
// sample identity names that reader (or the request writer) and the sequence number of the
// request. No content filter: every reply of the service reaches the reader and the others
// are dropped. ROS 2's service QoS (RELIABLE, VOLATILE, KEEP_LAST 10), asynchronous
// publishing as rmw_fastrtps's default, the generated types under their ROS 2 names.
//
// It waits for its matches, then calls server_status and recall (replayed for a stored
// step) once each, resending after --resend-ms as docs/protocol.md's client policy says, and
// prints one JSON object. Exit codes: 0 both answered OK, 1 a call failed, 2 usage, 3 no
// himmd matched.

#include <fastdds/rtps/common/WriteParams.h>
#include <CLI/CLI.hpp>
#include <chrono>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "himm/common/logging.h"
#include "himm/common/mutex.h"
#include "himm/wire/dds.h"
#include "himm/wire/services.h"

namespace {

namespace fdds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using himm::CondVar;
using himm::Mutex;
using himm::MutexLock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

int64_t Seq(const rtps::SequenceNumber_t& s) { return (int64_t{s.high} << 32) | int64_t{s.low}; }

// One service's client endpoints, as rmw_fastrtps creates them.
template <typename Svc>
class RmwClient final : public fdds::DataReaderListener {
 public:
  using Request = typename Svc::Request;
  using Response = typename Svc::Response;

  bool Create(fdds::DomainParticipant* p, fdds::Publisher* pub, fdds::Subscriber* sub) {
    fdds::TypeSupport req(new typename Svc::RequestType());
    fdds::TypeSupport rep(new typename Svc::ResponseType());
    req.register_type(p);
    rep.register_type(p);
    auto* req_topic = p->create_topic(himm::wire::RequestTopic(Svc::kName), req.get_type_name(),
                                      fdds::TOPIC_QOS_DEFAULT);
    auto* rep_topic = p->create_topic(himm::wire::ReplyTopic(Svc::kName), rep.get_type_name(),
                                      fdds::TOPIC_QOS_DEFAULT);
    if (req_topic == nullptr || rep_topic == nullptr) return false;
    fdds::DataWriterQos wq = fdds::DATAWRITER_QOS_DEFAULT;
    fdds::DataReaderQos rq = fdds::DATAREADER_QOS_DEFAULT;
    for (auto* r : {&wq.reliability(), &rq.reliability()}) r->kind = fdds::RELIABLE_RELIABILITY_QOS;
    wq.durability().kind = rq.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    wq.history().kind = rq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    wq.history().depth = rq.history().depth = 10;
    wq.publish_mode().kind = fdds::ASYNCHRONOUS_PUBLISH_MODE;
    writer_ = pub->create_datawriter(req_topic, wq);
    reader_ = sub->create_datareader(rep_topic, rq, this);
    return writer_ != nullptr && reader_ != nullptr;
  }

  bool Matched() const {
    fdds::PublicationMatchedStatus pub;
    fdds::SubscriptionMatchedStatus sub;
    writer_->get_publication_matched_status(pub);
    reader_->get_subscription_matched_status(sub);
    return pub.current_count > 0 && sub.current_count > 0;
  }

  // Sends `request` until its reply comes or `deadline_ms` passes; the reply, with the time
  // and the attempts it took.
  struct Outcome {
    std::optional<Response> reply;
    double ms = 0;
    int attempts = 0;
    uint64_t foreign = 0;  // replies of other requests dropped meanwhile
  };
  Outcome Call(Request request, int resend_ms, int deadline_ms) {
    Outcome out;
    const auto t0 = Clock::now();
    const auto deadline = t0 + std::chrono::milliseconds(deadline_ms);
    int interval = resend_ms;
    auto next = t0;
    MutexLock lock(mu_);
    while (Clock::now() < deadline) {
      if (Clock::now() >= next) {
        rtps::WriteParams params;
        params.related_sample_identity().writer_guid() = reader_->guid();
        lock.Unlock();
        writer_->write(&request, params);
        lock.Lock();
        sent_.insert(Seq(params.sample_identity().sequence_number()));
        ++out.attempts;
        next = interval > 0 ? Clock::now() + std::chrono::milliseconds(interval) : deadline;
        interval *= 2;
      }
      cv_.WaitUntil(lock, std::min(next, deadline),
                    [&]() HIMM_REQUIRES(mu_) { return answer_.has_value(); });
      if (answer_) {
        out.reply = std::move(answer_);
        break;
      }
    }
    answer_.reset();
    sent_.clear();
    out.ms = MsSince(t0);
    out.foreign = foreign_;
    return out;
  }

  void on_data_available(fdds::DataReader* reader) override {
    Response reply;
    fdds::SampleInfo info;
    while (reader->take_next_sample(&reply, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      const rtps::GUID_t& to = info.related_sample_identity.writer_guid();
      const int64_t seq = Seq(info.related_sample_identity.sequence_number());
      MutexLock lock(mu_);
      if ((to == reader_->guid() || to == writer_->guid()) && sent_.contains(seq)) {
        answer_ = reply;
        cv_.NotifyAll();
      } else {
        ++foreign_;
      }
    }
  }

 private:
  fdds::DataWriter* writer_ = nullptr;
  fdds::DataReader* reader_ = nullptr;
  Mutex mu_;
  CondVar cv_;
  std::set<int64_t> sent_ HIMM_GUARDED_BY(mu_);  // sequence numbers of this call's sends
  std::optional<Response> answer_ HIMM_GUARDED_BY(mu_);
  uint64_t foreign_ HIMM_GUARDED_BY(mu_) = 0;
};

json CallJson(double ms, int attempts, int32_t code, const std::string& message) {
  return {{"ms", ms}, {"attempts", attempts}, {"code", code}, {"message", message}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Calls himmd's server_status and recall as a ROS 2 node on rmw_fastrtps_cpp."};
  himm::wire::DdsOptions options;
  std::string episode;
  uint32_t step = 0;
  int resend_ms = 250, deadline_ms = 5000, discovery_ms = 20000;
  app.add_option("--domain", options.domain, "DDS domain")->required();
  app.add_option("--partition", options.partition, "DDS partition");
  app.add_option("--interface", options.interfaces, "Interfaces to use");
  app.add_option("--peer", options.initial_peers, "Unicast discovery peers");
  app.add_option("--episode", episode, "Episode whose step recall replays")->required();
  app.add_option("--step", step, "The replayed step")->required();
  app.add_option("--resend-ms", resend_ms, "First resend interval; 0 never resends");
  app.add_option("--deadline-ms", deadline_ms, "Deadline of each call");
  app.add_option("--discovery-ms", discovery_ms, "How long to wait for himmd");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  himm::LogToStderr("himm-rmw-fastrtps-client", "warn", "text");
  options.security = {};

  auto participant = himm::wire::CreateParticipant(options, "himm-rmw-fastrtps-client");
  if (!participant.ok()) {
    std::cerr << "himm-rmw-fastrtps-client: " << participant.status().ToString() << "\n";
    return 1;
  }
  fdds::DomainParticipant* p = *participant;
  fdds::PublisherQos pub_qos = fdds::PUBLISHER_QOS_DEFAULT;
  fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
  if (!options.partition.empty()) {
    pub_qos.partition().push_back(options.partition.c_str());
    sub_qos.partition().push_back(options.partition.c_str());
  }
  auto* pub = p->create_publisher(pub_qos);
  auto* sub = p->create_subscriber(sub_qos);
  const auto t0 = Clock::now();
  int rc = 0;
  {
    RmwClient<himm::wire::ServerStatusService> status;
    RmwClient<himm::wire::RecallService> recall;
    if (!status.Create(p, pub, sub) || !recall.Create(p, pub, sub)) {
      std::cerr << "himm-rmw-fastrtps-client: cannot create the endpoints\n";
      himm::wire::DeleteParticipant(p);
      return 1;
    }
    while (!(status.Matched() && recall.Matched()) && MsSince(t0) < discovery_ms) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    if (!(status.Matched() && recall.Matched())) {
      std::cerr << "himm-rmw-fastrtps-client: no himmd matched within " << discovery_ms << " ms\n";
      himm::wire::DeleteParticipant(p);
      return 3;
    }
    json out = {{"discovery_ms", MsSince(t0)}};
    const std::string client_id = "rmw-fastrtps-" + std::to_string(getpid());

    himm_msgs::srv::ServerStatus_Request sreq;
    sreq.header().client_id(client_id);
    sreq.header().request_id(1);
    auto s = status.Call(sreq, resend_ms, deadline_ms);
    if (s.reply) {
      out["server_status_call"] =
          CallJson(s.ms, s.attempts, s.reply->status().code(), s.reply->status().message());
      out["server_status"] = {{"episodes", s.reply->episodes()},
                              {"observations", s.reply->observations()}};
      rc |= s.reply->status().code() != 0;
    } else {
      out["server_status_call"] = CallJson(s.ms, s.attempts, -1, "no reply before the deadline");
      rc = 1;
    }

    himm_msgs::srv::Recall_Request rreq;
    rreq.header().client_id(client_id);
    rreq.header().request_id(2);
    rreq.episode_id(episode);
    rreq.k(10);
    rreq.replay_step({step});
    auto r = recall.Call(rreq, resend_ms, deadline_ms);
    if (r.reply) {
      json candidates = json::array();
      for (const auto& c : r.reply->candidates()) {
        candidates.push_back({{"episode_id", c.episode_id()},
                              {"step", c.step()},
                              {"similarity", c.similarity()},
                              {"verified", c.verified()}});
      }
      out["recall_call"] =
          CallJson(r.ms, r.attempts, r.reply->status().code(), r.reply->status().message());
      out["recall"] = {{"selected_episode_id", r.reply->selected_episode_id()},
                       {"explore", r.reply->explore()},
                       {"candidates", candidates},
                       {"evidence", r.reply->evidence().size()}};
      rc |= r.reply->status().code() != 0;
    } else {
      out["recall_call"] = CallJson(r.ms, r.attempts, -1, "no reply before the deadline");
      rc = 1;
    }
    out["foreign_replies_dropped"] = s.foreign + r.foreign;
    std::cout << out.dump() << std::endl;
    pub->delete_contained_entities();
    sub->delete_contained_entities();
  }
  himm::wire::DeleteParticipant(p);
  return rc;
}
