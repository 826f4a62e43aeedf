# Outcome of a call; 0 is OK, the others are in docs/protocol.md.
int32 code
string message
