# A cluster of free map cells bordering unexplored space.
uint32 id
float64 x
float64 y
uint32 cells
