# A vector in a named embedding space; an empty space means "no embedding".
string space
float32[] values
