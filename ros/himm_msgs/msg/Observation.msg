# One posed RGB-D observation step of an episode.
string episode_id
uint32 step
int64 stamp_ns
Pose pose
Intrinsics intrinsics
Image rgb
Image depth
Embedding global_embedding
Region[] regions
string cognitive_state
string decision_log
