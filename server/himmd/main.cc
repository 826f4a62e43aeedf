// himmd: the himm memory server. Its lifecycle (configure, activate, run, shut down) is the
// Himmd class's (himmd.h).

#include "himmd.h"

int main(int argc, char** argv) {
  himm::server::Himmd himmd;
  if (const auto exit_code = himmd.Configure(argc, argv)) return *exit_code;
  if (!himmd.Activate().ok()) return 1;
  return himmd.Shutdown(himmd.Run());
}
