# Where a rule came from: an episode and the steps it explains.
string episode_id
uint32[] steps
