#include "raw_echo.h"

#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <mutex>
#include <unordered_set>

#include "EchoPubSubTypes.h"
#include "himm/common/child_process.h"
#include "himm/wire/dds.h"

namespace himm::bench {
namespace {

namespace dds = eprosima::fastdds::dds;
using Echo = himm_bench::msg::Echo;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

constexpr const char* kRequestTopic = "himm_bench/echo_request";
constexpr const char* kReplyTopic = "himm_bench/echo_reply";
constexpr uint32_t kMaxReplyBytes = 16u << 20;

// One participant writing `out` and reading `in` with himm's service QoS.
class Endpoints {
 public:
  ~Endpoints() { Close(); }

  Status Create(const wire::DdsOptions& o, const char* name, const char* out, const char* in,
                dds::DataReaderListener* listener) {
    HIMM_ASSIGN_OR_RETURN(participant_, wire::CreateParticipant(o, name));
    dds::TypeSupport type(new himm_bench::msg::EchoPubSubType());
    if (type.register_type(participant_) != ReturnCode_t::RETCODE_OK) {
      return Status::Internal("cannot register the echo type");
    }
    dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
    dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
    if (!o.partition.empty()) wire::SetPartitions({o.partition}, pub_qos, sub_qos);
    auto* pub = participant_->create_publisher(pub_qos);
    auto* sub = participant_->create_subscriber(sub_qos);
    auto* out_topic = participant_->create_topic(out, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    auto* in_topic = participant_->create_topic(in, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    if (pub == nullptr || sub == nullptr || out_topic == nullptr || in_topic == nullptr) {
      return Status::Internal("cannot create the echo topics");
    }
    writer_ = pub->create_datawriter(out_topic, wire::ServiceWriterQos(o));
    if (writer_ == nullptr) return Status::Internal("cannot create the echo writer");
    reader_ = sub->create_datareader(in_topic, wire::ServiceReaderQos(), listener);
    if (reader_ == nullptr) return Status::Internal("cannot create the echo reader");
    return Status::Ok();
  }

  // Deletes the participant; no listener call runs after it returns.
  void Close() {
    wire::DeleteParticipant(participant_);
    participant_ = nullptr;
    writer_ = nullptr;
    reader_ = nullptr;
  }

  dds::DataWriter* writer() const { return writer_; }

 private:
  dds::DomainParticipant* participant_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
};

}  // namespace

struct EchoServer::Impl final : dds::DataReaderListener {
  ~Impl() override { endpoints.Close(); }

  void on_data_available(dds::DataReader* reader) override {
    Echo request;
    dds::SampleInfo info;
    while (reader->take_next_sample(&request, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      Echo reply;
      reply.id(request.id());
      reply.payload().resize(std::min(request.reply_bytes(), kMaxReplyBytes));
      endpoints.writer()->write(&reply);
    }
  }

  Endpoints endpoints;
};

EchoServer::EchoServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EchoServer::~EchoServer() = default;

Result<std::unique_ptr<EchoServer>> EchoServer::Start(const wire::DdsOptions& dds) {
  auto impl = std::make_unique<Impl>();
  HIMM_RETURN_IF_ERROR(
      impl->endpoints.Create(dds, "himm-bench-echo", kReplyTopic, kRequestTopic, impl.get()));
  return std::unique_ptr<EchoServer>(new EchoServer(std::move(impl)));
}

struct EchoClient::Impl final : dds::DataReaderListener {
  ~Impl() override { endpoints.Close(); }

  void on_data_available(dds::DataReader* reader) override {
    Echo reply;
    dds::SampleInfo info;
    while (reader->take_next_sample(&reply, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      std::lock_guard<std::mutex> lock(mu);
      if (reply.id() >= first_counted) {
        replied.insert(reply.id());
        cv.notify_all();
      }
    }
  }

  // Sends request `id` asking for `reply_bytes` back.
  bool Send(uint64_t id, uint32_t reply_bytes) {
    request.id(id);
    request.reply_bytes(reply_bytes);
    return endpoints.writer()->write(&request);
  }

  // Waits until `done()` holds (under mu); false on timeout.
  template <typename Pred>
  bool WaitUntil(std::unique_lock<std::mutex>& lock, int timeout_ms, Pred done) {
    return cv.wait_for(lock, std::chrono::milliseconds(timeout_ms), done);
  }

  // Counts only replies to ids from `first` on.
  void StartCounting(uint64_t first) {
    std::lock_guard<std::mutex> lock(mu);
    first_counted = first;
    replied.clear();
  }

  Endpoints endpoints;
  Echo request;
  uint64_t next_id = 1;
  std::mutex mu;
  std::condition_variable cv;
  uint64_t first_counted = 0;
  std::unordered_set<uint64_t> replied;
};

EchoClient::EchoClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
EchoClient::~EchoClient() = default;

Result<std::unique_ptr<EchoClient>> EchoClient::Connect(const wire::DdsOptions& dds,
                                                        int timeout_ms) {
  auto impl = std::make_unique<Impl>();
  HIMM_RETURN_IF_ERROR(impl->endpoints.Create(dds, "himm-bench-echo-client", kRequestTopic,
                                              kReplyTopic, impl.get()));
  // Requests written before the echo server's reader matches, and replies before this
  // reader matches on its side, are dropped (VOLATILE): probe until one comes back.
  Impl& c = *impl;
  c.StartCounting(c.next_id);
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < until) {
    c.Send(c.next_id++, 0);
    std::unique_lock<std::mutex> lock(c.mu);
    if (c.WaitUntil(lock, 250, [&] { return !c.replied.empty(); })) {
      return std::unique_ptr<EchoClient>(new EchoClient(std::move(impl)));
    }
  }
  return Status::DeadlineExceeded("no echo server answered within " + std::to_string(timeout_ms) +
                                  " ms");
}

Result<Latency> EchoClient::RoundTrips(int calls, size_t request_bytes, size_t reply_bytes,
                                       int timeout_ms) {
  std::vector<double> us;
  HIMM_RETURN_IF_ERROR(RoundTripsInto(calls, request_bytes, reply_bytes, us, timeout_ms));
  return Summarise(std::move(us));
}

Status EchoClient::RoundTripsInto(int calls, size_t request_bytes, size_t reply_bytes,
                                  std::vector<double>& us, int timeout_ms) {
  Impl& c = *impl_;
  c.request.payload().assign(request_bytes, 0x5a);
  c.StartCounting(c.next_id);
  Status failed = Status::Ok();
  TimeInto(
      calls,
      [&](int) {
        if (!failed.ok()) return;
        const uint64_t id = c.next_id++;
        c.Send(id, static_cast<uint32_t>(reply_bytes));
        std::unique_lock<std::mutex> lock(c.mu);
        if (!c.WaitUntil(lock, timeout_ms, [&] { return c.replied.contains(id); })) {
          failed = Status::DeadlineExceeded("echo " + std::to_string(id) + " had no reply within " +
                                            std::to_string(timeout_ms) + " ms");
        }
      },
      us);
  return failed;
}

Result<double> EchoClient::Stream(int samples, size_t request_bytes, size_t window,
                                  int timeout_ms) {
  Impl& c = *impl_;
  c.request.payload().assign(request_bytes, 0x5a);
  const uint64_t first = c.next_id;
  c.StartCounting(first);
  const int64_t t0 = SystemClock().MonotonicNs();
  for (int i = 0; i < samples; ++i) {
    {
      std::unique_lock<std::mutex> lock(c.mu);
      const auto sent = static_cast<size_t>(i);
      if (!c.WaitUntil(lock, timeout_ms, [&] { return sent - c.replied.size() < window; })) {
        return Status::DeadlineExceeded("the echo stream stalled for " +
                                        std::to_string(timeout_ms) + " ms");
      }
    }
    c.Send(c.next_id++, 0);
  }
  std::unique_lock<std::mutex> lock(c.mu);
  if (!c.WaitUntil(lock, timeout_ms,
                   [&] { return c.replied.size() == static_cast<size_t>(samples); })) {
    return Status::DeadlineExceeded("the echo stream's last replies did not come within " +
                                    std::to_string(timeout_ms) + " ms");
  }
  return static_cast<double>(samples) / Seconds(SystemClock().MonotonicNs() - t0);
}

void AddEchoServerOptions(CLI::App& app, EchoServerArgs& args) {
  app.add_flag("--echo-server", args.serve)->group("");
  app.add_option("--echo-domain", args.domain)->group("");
  app.add_option("--echo-partition", args.partition)->group("");
}

int RunEchoServer(const EchoServerArgs& args) {
  wire::DdsOptions dds = LoopbackDds();
  dds.domain = args.domain;
  dds.partition = args.partition;
  return ServeEchoUntilSignalled(dds);
}

int ServeEchoUntilSignalled(const wire::DdsOptions& dds) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  auto server = EchoServer::Start(dds);
  if (!server.ok()) {
    std::fprintf(stderr, "echo server: %s\n", server.status().ToString().c_str());
    return 1;
  }
  int sig = 0;
  sigwait(&set, &sig);
  return 0;
}

Result<std::unique_ptr<EchoInChild>> EchoInChild::Start(const std::string& self,
                                                        const std::string& log,
                                                        const wire::DdsOptions& dds) {
  std::unique_ptr<EchoInChild> echo(new EchoInChild());
  if (!echo->process_.Start(self,
                            {"--echo-server", "--echo-domain", std::to_string(dds.domain),
                             "--echo-partition", dds.partition},
                            log, log)) {
    return Status::Internal("cannot start the echo server (fork failed)");
  }
  HIMM_ASSIGN_OR_RETURN(echo->client_, EchoClient::Connect(dds, 15000));
  return echo;
}

EchoInChild::~EchoInChild() {
  client_.reset();  // leave the domain before the server does
  process_.Stop(SIGTERM);
}

Result<Latency> RawEchoInChild(const std::string& self, const std::string& log,
                               const wire::DdsOptions& dds, int calls,
                               std::pair<size_t, size_t> sizes) {
  HIMM_ASSIGN_OR_RETURN(std::unique_ptr<EchoInChild> echo, EchoInChild::Start(self, log, dds));
  HIMM_RETURN_IF_ERROR(echo->client().RoundTrips(calls, sizes.first, sizes.second).status());
  return echo->client().RoundTrips(calls, sizes.first, sizes.second);
}

}  // namespace himm::bench
