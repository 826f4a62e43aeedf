#include "text.h"

#include <cctype>
#include <sstream>

#include "himm/common/text.h"

namespace himm::agent {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool Mentions(const std::string& text, const std::string& word) {
  if (word.empty()) return false;
  const std::string t = Lower(text), w = Lower(word);
  const auto alpha = [](char c) { return std::isalpha(static_cast<unsigned char>(c)) != 0; };
  for (size_t at = t.find(w); at != std::string::npos; at = t.find(w, at + 1)) {
    const bool start = at == 0 || !alpha(t[at - 1]);
    const size_t end = at + w.size();
    const bool stop = end >= t.size() || !alpha(t[end]) ||
                      (t[end] == 's' && (end + 1 >= t.size() || !alpha(t[end + 1])));
    if (start && stop) return true;
  }
  return false;
}

std::string Fixed(double v, int digits) { return himm::Fixed(v, digits); }

std::string At(const Eigen::Vector2d& p) { return "(" + Fixed(p.x()) + ", " + Fixed(p.y()) + ")"; }

}  // namespace himm::agent
