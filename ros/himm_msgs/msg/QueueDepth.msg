string name
uint32 depth
uint32 capacity
