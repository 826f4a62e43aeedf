# A stored region that matches one component of a goal query, with where it was seen.
string tier
string query
float32 similarity
int64 region_id
int64 observation_id
string episode_id
string environment_id
uint32 step
int64 stamp_ns
Pose pose
string label
float32 score
Box2D box
Box3D[<=1] box_3d
ObjectInstance[<=1] object
string stale_reason
