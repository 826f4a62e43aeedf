#pragma once

// The remote reasoner's prompt templates: versioned files under server/prompts/ (one per
// decision, "<decision>.v<N>.txt"), compiled into himmd and optionally read from a directory
// instead. A template holds the system prompt, a line "=== user ===", and the user text;
// {{name}} placeholders are filled in per call.

#include <map>
#include <string>
#include <string_view>

#include "himm/common/status.h"

namespace himm::server {

struct Prompt {
  std::string system;
  std::string user;
};

// The template `file` ("verify_place.v1.txt") from `dir` when set, else the compiled-in one.
// NOT_FOUND for an unknown name, INVALID_ARGUMENT when the separator line is missing.
Result<Prompt> LoadPrompt(const std::string& file, const std::string& dir = "");

// Replaces every {{key}} by its value; INVALID_ARGUMENT naming a placeholder left unfilled.
Result<std::string> FillPrompt(const std::string& text,
                               const std::map<std::string, std::string>& values);

}  // namespace himm::server
