# One committed change to himm's memory, on the topic /himm/events (RELIABLE,
# TRANSIENT_LOCAL, the last 256 kept). Same layout as idl/himm_msgs/msg/Events.idl.
uint64 seq                # 1, 2, ... within one himmd run, without gaps
int64 server_start_ns     # identifies the run: sequences restart with it
int64 stamp_ns            # UNIX ns when the change was committed
string kind               # episode_begun, episode_ended, episode_deleted, rules_added, rule_deleted
string episode_id         # the episode, or the episode rules were extracted from
string environment_id
string robot_id
string[<=64] rule_ids     # rules added (at most 64 named) or the rule deleted
uint32 count              # observations deleted; rules added
