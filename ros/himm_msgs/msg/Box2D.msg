# Axis-aligned 2D box in pixels: top-left corner and size.
float32 x
float32 y
float32 width
float32 height
