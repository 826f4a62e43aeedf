# Carried first in every request.
string client_id   # unique per client process; replies are filtered on it
uint64 request_id  # unique per client; a retry re-sends the same id
uint32 deadline_ms # reply wanted within this many ms of sending; 0 = no deadline
