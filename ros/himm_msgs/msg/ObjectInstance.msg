# An object instance of an environment and its state as himmd assessed it.
int64 id
string environment_id
string label
string[] attributes
Box3D box
string state
float64 confidence
int64 state_since_ns
int64 first_seen_ns
int64 last_seen_ns
int64 last_absent_ns
uint32 sightings
uint32 absences
