# A sighting (a region of a stored view) or an absence (a view that showed the place empty).
bool absent
string episode_id
uint32 step
int64 stamp_ns
Pose pose
Box3D box
