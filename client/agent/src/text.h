#pragma once

// Words and numbers in the agent's decision texts (private to himm_agent).

#include <Eigen/Core>
#include <string>

namespace himm::agent {

// `s` in lower case (ASCII).
std::string Lower(std::string s);

// Whether `text` names `word` as whole words, case-insensitive; a plural "s" still matches.
bool Mentions(const std::string& text, const std::string& word);

// `v` with `digits` digits after the point.
std::string Fixed(double v, int digits = 1);

// A position as "(x, y)", one decimal.
std::string At(const Eigen::Vector2d& p);

}  // namespace himm::agent
