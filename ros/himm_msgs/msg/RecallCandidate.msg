# A past view recalled for the current one, with the reasoner's verdict.
int64 observation_id
string episode_id
uint32 step
Pose pose
float32 similarity
bool verified
string reason
