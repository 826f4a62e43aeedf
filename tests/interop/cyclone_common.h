/* What the Cyclone DDS test clients share: time, errors, ROS 2 type names, the participant
 * on the test's interface and peer, rmw_cyclonedds's request header and client id, JSON
 * strings and number options. */
#pragma once

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "dds/dds.h"

/* rmw_cyclonedds's request header, in front of every request and reply message. */
typedef struct RmwHeader {
  uint64_t guid;
  int64_t seq;
} RmwHeader;
#define RMW_PREFIX sizeof(RmwHeader)

/* One service as seen from a client: its topics under ROS 2 names and types, its request
 * writer and reply reader. */
typedef struct Service {
  /* himmd's "server_status", "distill_rules/_action/send_goal", or a full ROS 2 name
   * ("/himm_recorder/begin_episode") */
  const char* name;
  const dds_topic_descriptor_t* request_type;
  const dds_topic_descriptor_t* reply_type;
  char request_type_name[128];
  char reply_type_name[128];
  size_t reply_status_offset; /* of ReplyStatus in a himm reply struct */
  dds_entity_t writer;
  dds_entity_t reader;
  dds_entity_t waitset;
  uint64_t writer_iid; /* rmw_cyclonedds: the guid of this client's requests */
} Service;

/* Where himmd is and how long to wait for it: the options every client takes. */
typedef struct Connection {
  uint32_t domain;
  bool have_domain;
  const char* partition;
  const char* interface;
  const char* peer;
  int deadline_ms;
  int discovery_ms;
} Connection;
/* Takes the option `name` with `value` into `c` when it is one of --domain, --partition,
 * --interface, --peer, --deadline-ms, --discovery-ms with a valid value. */
bool ParseConnectionOption(const char* name, const char* value, Connection* c);

/* The program's name in errors ("himm-cyclone-client"). */
extern const char* cyclone_program;

double NowMs(void);
/* Prints "<program>: <what>: <Cyclone's reason>" and exits with `code`. */
void Die(int code, const char* what, dds_return_t rc);

/* The descriptor idlc generated for `d` (the message, or its rmw_cyclonedds wrapper), under
 * the type name ROS 2 registers for the message `plain`: "himm_msgs::srv::X" becomes
 * "himm_msgs::srv::dds_::X_". `name` (of `cap` bytes) holds the name; the copy lives as
 * long as the process unless freed. */
const dds_topic_descriptor_t* Renamed(const dds_topic_descriptor_t* d,
                                      const dds_topic_descriptor_t* plain, char* name, size_t cap);

/* rmw_cyclonedds's "clientid=xx.xx...;" user data, random per process, into `out`. */
void RmwClientIdUserData(char* out, size_t cap);

/* A participant on the connection's domain (on its interface and unicast peer when given)
 * with a publisher and a subscriber in its partition. */
typedef struct Site {
  dds_entity_t participant;
  dds_entity_t publisher;
  dds_entity_t subscriber;
} Site;
Site CreateSite(const Connection* c);
/* Deletes the site's participant and the domain made for it (every Cyclone entity), then the
 * renamed descriptors of the `n` services. */
void DeleteSite(Site site, Service* services, int n);

/* The service's topics (rq/himm/<name>Request, rr/himm/<name>Reply; rq<name>Request and
 * rr<name>Reply for a full name), writer and reader with
 * ROS 2's service QoS, `user_data` on both when given, and a waitset on the reader. */
void CreateService(dds_entity_t participant, dds_entity_t publisher, dds_entity_t subscriber,
                   const char* user_data, Service* s);
/* Whether both endpoints have matched himmd's. */
bool Matched(const Service* s);

void JsonString(FILE* f, const char* s);
bool ParseInt(const char* s, long lo, long hi, long* out);
