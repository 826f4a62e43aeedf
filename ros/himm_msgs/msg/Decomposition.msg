# An instruction split into what the robot must find.
string target_object
string[] relative_objects
string[] relative_areas
string[] attributes
