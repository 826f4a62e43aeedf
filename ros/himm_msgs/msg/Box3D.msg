# Axis-aligned 3D box in the environment frame, metres.
Point min
Point max
