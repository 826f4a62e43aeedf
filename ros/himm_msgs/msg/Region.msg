string label
float32 score
Box2D box
uint8[] mask_png
Box3D[<=1] box_3d
Embedding embedding
string source  # empty: the robot's; "himmd:<model>": himmd proposed it
