# What rule extraction did with one episode.
string episode_id
string extractor
float64 threshold
string outcome
uint32[] deviations
string pseudocode
uint32 rules_added
uint32 rules_merged
int64 extracted_ns
