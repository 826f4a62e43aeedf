bool success
string answer
float64 path_length
