#include "himm/common/labels.h"

#include <algorithm>
#include <cctype>
#include <iterator>
#include <sstream>

#include "himm/common/text.h"

namespace himm {
namespace {

// Words a detector's label may carry before the category: colours, materials, finishes.
constexpr std::string_view kAttributeWords[] = {
    "red",    "green",  "blue",  "yellow",  "white",   "black",  "grey",    "gray",
    "brown",  "orange", "pink",  "purple",  "beige",   "silver", "golden",  "gold",
    "wooden", "metal",  "glass", "leather", "plastic", "fabric", "striped", "marble"};

}  // namespace

std::pair<std::string, std::vector<std::string>> SplitLabel(std::string_view label) {
  std::istringstream words{std::string(label)};
  std::vector<std::string> attributes, rest;
  std::string w;
  while (words >> w) {
    std::transform(w.begin(), w.end(), w.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    const bool attribute =
        rest.empty() && std::find(std::begin(kAttributeWords), std::end(kAttributeWords), w) !=
                            std::end(kAttributeWords);
    (attribute ? attributes : rest).push_back(w);
  }
  if (rest.empty() && !attributes.empty()) {  // "orange" alone is the fruit
    rest.push_back(attributes.back());
    attributes.pop_back();
  }
  std::sort(attributes.begin(), attributes.end());
  attributes.erase(std::unique(attributes.begin(), attributes.end()), attributes.end());
  return {JoinWords(rest), attributes};
}

bool AttributesAgree(const std::vector<std::string>& a, const std::vector<std::string>& b) {
  return std::includes(a.begin(), a.end(), b.begin(), b.end()) ||
         std::includes(b.begin(), b.end(), a.begin(), a.end());
}

std::vector<std::string> VoteAttributes(AttributeVotes& votes, const std::vector<std::string>& read,
                                        const std::vector<std::string>& current) {
  if (!read.empty()) ++votes[read];
  const auto most = std::max_element(
      votes.begin(), votes.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
  if (most == votes.end()) return current;
  const auto now = votes.find(current);
  if (now != votes.end() && now->second == most->second) return current;
  return most->first;
}

}  // namespace himm
