#include "cyclone_common.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

const char* cyclone_program = "himm-cyclone";

double NowMs(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

void Die(int code, const char* what, dds_return_t rc) {
  fprintf(stderr, "%s: %s: %s\n", cyclone_program, what, rc < 0 ? dds_strretcode(rc) : "");
  exit(code);
}

const dds_topic_descriptor_t* Renamed(const dds_topic_descriptor_t* d,
                                      const dds_topic_descriptor_t* plain, char* name, size_t cap) {
  const char* sep = strrchr(plain->m_typename, ':');
  const size_t module_len = (size_t)(sep - plain->m_typename) + 1;
  snprintf(name, cap, "%.*sdds_::%s_", (int)module_len, plain->m_typename, sep + 1);
  dds_topic_descriptor_t r = {
      .m_size = d->m_size,
      .m_align = d->m_align,
      .m_flagset = d->m_flagset,
      .m_nkeys = d->m_nkeys,
      .m_typename = name,
      .m_keys = d->m_keys,
      .m_nops = d->m_nops,
      .m_ops = d->m_ops,
      .m_meta = d->m_meta,
  };
  dds_topic_descriptor_t* copy = malloc(sizeof *copy);
  if (copy == NULL) Die(1, "allocate a type descriptor", 0);
  memcpy(copy, &r, sizeof r);
  return copy;
}

static dds_entity_t CreateParticipant(uint32_t domain_id, const char* interface, const char* peer) {
  char config[1024] = "";
  if (interface != NULL || peer != NULL) {
    char iface[256] = "";
    char peers[256] = "";
    if (interface != NULL) {
      snprintf(iface, sizeof iface,
               "<Interfaces><NetworkInterface address=\"%s\"/></Interfaces>"
               "<AllowMulticast>false</AllowMulticast>",
               interface);
    }
    if (peer != NULL) {
      snprintf(peers, sizeof peers,
               "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>60"
               "</MaxAutoParticipantIndex><Peers><Peer address=\"%s\"/></Peers>",
               peer);
    }
    snprintf(config, sizeof config,
             "<CycloneDDS><Domain><General>%s</General><Discovery>%s</Discovery></Domain>"
             "</CycloneDDS>",
             iface, peers);
  }
  const dds_entity_t domain = dds_create_domain(domain_id, config[0] != 0 ? config : NULL);
  if (domain < 0) Die(1, "create the domain", domain);
  const dds_entity_t participant = dds_create_participant(domain_id, NULL, NULL);
  if (participant < 0) Die(1, "create the participant", participant);
  return participant;
}

Site CreateSite(const Connection* c) {
  Site site = {.participant = CreateParticipant(c->domain, c->interface, c->peer)};
  dds_qos_t* qos = dds_create_qos();
  if (c->partition[0] != 0) dds_qset_partition1(qos, c->partition);
  site.publisher = dds_create_publisher(site.participant, qos, NULL);
  site.subscriber = dds_create_subscriber(site.participant, qos, NULL);
  dds_delete_qos(qos);
  if (site.publisher < 0 || site.subscriber < 0) {
    Die(1, "create the publisher and subscriber", -1);
  }
  return site;
}

void DeleteSite(Site site, Service* services, int n) {
  dds_delete(site.participant);
  dds_delete(DDS_CYCLONEDDS_HANDLE);
  for (int i = 0; i < n; ++i) {
    free((void*)services[i].request_type);
    free((void*)services[i].reply_type);
  }
}

void RmwClientIdUserData(char* out, size_t cap) {
  srand((unsigned)getpid() ^ (unsigned)time(NULL));
  int len = snprintf(out, cap, "clientid=%02x", rand() & 0xff);
  for (int i = 1; i < 16; ++i) len += snprintf(out + len, cap - (size_t)len, ".%x", rand() & 0xff);
  snprintf(out + len, cap - (size_t)len, ";");
}

void CreateService(dds_entity_t participant, dds_entity_t publisher, dds_entity_t subscriber,
                   const char* user_data, Service* s) {
  char topic[160];
  dds_qos_t* qos = dds_create_qos();
  /* docs/protocol.md's service QoS: ROS 2 services_default (depth 10 matches himmd's 64). */
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 10);
  if (user_data != NULL) dds_qset_userdata(qos, user_data, strlen(user_data));
  /* A full ROS 2 name ("/himm_recorder/begin_episode") as it is, else one of himmd's. */
  const char* prefix = s->name[0] == '/' ? "" : "/himm/";
  snprintf(topic, sizeof topic, "rq%s%sRequest", prefix, s->name);
  dds_entity_t req = dds_create_topic(participant, s->request_type, topic, NULL, NULL);
  if (req < 0) Die(1, "create the request topic", req);
  snprintf(topic, sizeof topic, "rr%s%sReply", prefix, s->name);
  dds_entity_t rep = dds_create_topic(participant, s->reply_type, topic, NULL, NULL);
  if (rep < 0) Die(1, "create the reply topic", rep);
  s->writer = dds_create_writer(publisher, req, qos, NULL);
  if (s->writer < 0) Die(1, "create the request writer", s->writer);
  s->reader = dds_create_reader(subscriber, rep, qos, NULL);
  if (s->reader < 0) Die(1, "create the reply reader", s->reader);
  dds_delete_qos(qos);
  if (dds_get_instance_handle(s->writer, &s->writer_iid) < 0) Die(1, "read the writer's handle", 0);
  s->waitset = dds_create_waitset(participant);
  dds_entity_t cond = dds_create_readcondition(s->reader, DDS_ANY_STATE);
  dds_waitset_attach(s->waitset, cond, 0);
}

bool Matched(const Service* s) {
  dds_publication_matched_status_t pub;
  dds_subscription_matched_status_t sub;
  if (dds_get_publication_matched_status(s->writer, &pub) < 0) return false;
  if (dds_get_subscription_matched_status(s->reader, &sub) < 0) return false;
  return pub.current_count > 0 && sub.current_count > 0;
}

void JsonString(FILE* f, const char* s) {
  fputc('"', f);
  for (const unsigned char* p = (const unsigned char*)(s != NULL ? s : ""); *p != 0; ++p) {
    if (*p == '"' || *p == '\\') {
      fprintf(f, "\\%c", *p);
    } else if (*p < 0x20) {
      fprintf(f, "\\u%04x", *p);
    } else {
      fputc(*p, f);
    }
  }
  fputc('"', f);
}

bool ParseInt(const char* s, long lo, long hi, long* out) {
  char* end = NULL;
  errno = 0;
  const long v = strtol(s, &end, 10);
  if (errno != 0 || end == s || *end != 0 || v < lo || v > hi) return false;
  *out = v;
  return true;
}

bool ParseConnectionOption(const char* name, const char* value, Connection* c) {
  long n = 0;
  if (strcmp(name, "--domain") == 0 && ParseInt(value, 0, 232, &n)) {
    c->domain = (uint32_t)n;
    c->have_domain = true;
  } else if (strcmp(name, "--partition") == 0) {
    c->partition = value;
  } else if (strcmp(name, "--interface") == 0) {
    c->interface = value;
  } else if (strcmp(name, "--peer") == 0) {
    c->peer = value;
  } else if (strcmp(name, "--deadline-ms") == 0 && ParseInt(value, 1, 600000, &n)) {
    c->deadline_ms = (int)n;
  } else if (strcmp(name, "--discovery-ms") == 0 && ParseInt(value, 1, 600000, &n)) {
    c->discovery_ms = (int)n;
  } else {
    return false;
  }
  return true;
}
