// libFuzzer target: the parsers of what OpenAI-protocol model servers answer, the chat
// answer (choices[0].message.content as JSON, checked against a decision schema) and the
// embeddings reply. The first byte picks the parser and the expected vector count.

#include <cstdint>
#include <string>

#include "himm/server/chat_client.h"
#include "himm/server/remote_embedder.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string body(reinterpret_cast<const char*>(data + 1), size - 1);
  if (data[0] & 1) {
    static const nlohmann::json schema = himm::server::ObjectSchema(
        {{"verdict", {{"type", "boolean"}}},
         {"reason", {{"type", "string"}}},
         {"choice", {{"type", "integer"}, {"minimum", 0}, {"maximum", 9}}},
         {"items", {{"type", "array"}, {"items", {{"type", "string"}}}}}});
    (void)himm::server::ParseChatAnswer(body, schema);
  } else {
    (void)himm::server::ParseEmbeddingsReply(body, 1 + (data[0] >> 1) % 4, 4, "fuzz");
  }
  return 0;
}
