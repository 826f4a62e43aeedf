# What rule extraction over many episodes (the action /himm/distill_rules) did with one.
string episode_id
ReplyStatus status
bool already_extracted
ExtractionRecord record
uint32 added
uint32 merged
