# A semantic-memory rule keyed to a variable or function of the agent workflow P.
string rule_id
string key
string form
string when
string then
string category
string question
Embedding question_embedding
RuleSource[] sources
uint32 support
uint32 retrieved
int64 created_ns
int64 updated_ns
