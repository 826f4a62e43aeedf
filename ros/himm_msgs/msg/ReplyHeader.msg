# Carried first in every reply: the ids of the request it answers.
string client_id
uint64 request_id
