#include "himm/server/decomposition.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <set>
#include <sstream>

#include "himm/common/text.h"

namespace himm::server {
namespace {

using Words = std::vector<std::string>;

const std::set<std::string, std::less<>> kDeterminers = {
    "the", "a",     "an",   "this", "that", "these", "those", "my",  "our",  "your",
    "its", "their", "some", "any",  "each", "every", "one",   "two", "three"};
const std::set<std::string, std::less<>> kAttributes = {
    "white",  "black",     "red",    "blue",   "green",  "yellow",   "orange",   "purple",
    "pink",   "brown",     "grey",   "gray",   "silver", "gold",     "golden",   "beige",
    "dark",   "light",     "wooden", "wood",   "metal",  "metallic", "plastic",  "leather",
    "fabric", "stainless", "steel",  "marble", "big",    "small",    "large",    "little",
    "tall",   "short",     "long",   "round",  "square", "striped",  "colorful", "colourful",
    "old",    "new",       "full",   "empty"};
// Words that end a noun phrase: verbs, auxiliaries, conjunctions, question words.
const std::set<std::string, std::less<>> kStops = {
    "is",       "are",   "was",    "were",    "be",       "been",   "has",     "have",    "had",
    "does",     "do",    "did",    "can",     "could",    "should", "would",   "will",    "and",
    "or",       "but",   "which",  "that",    "who",      "where",  "what",    "when",    "how",
    "with",     "there", "it",     "located", "situated", "placed", "hanging", "mounted", "sitting",
    "standing", "lying", "turned", "open",    "closed",   "made",   "used",    "meant",   "for",
    "if",       "so",    "than",   "as",      "to"};
// Spatial relations, longest first where one contains another.
const std::vector<Words> kRelations = {{"to", "the", "left", "side", "of"},
                                       {"to", "the", "right", "side", "of"},
                                       {"on", "the", "left", "side", "of"},
                                       {"on", "the", "right", "side", "of"},
                                       {"to", "the", "left", "of"},
                                       {"to", "the", "right", "of"},
                                       {"on", "the", "left", "of"},
                                       {"on", "the", "right", "of"},
                                       {"in", "front", "of"},
                                       {"on", "top", "of"},
                                       {"at", "the", "end", "of"},
                                       {"next", "to"},
                                       {"close", "to"},
                                       {"left", "of"},
                                       {"right", "of"},
                                       {"in", "between"},
                                       {"above"},
                                       {"below"},
                                       {"under"},
                                       {"underneath"},
                                       {"beneath"},
                                       {"behind"},
                                       {"beside"},
                                       {"near"},
                                       {"between"},
                                       {"on"},
                                       {"in"},
                                       {"inside"},
                                       {"against"},
                                       {"by"},
                                       {"over"},
                                       {"across"},
                                       {"at"},
                                       {"of"},
                                       {"from"},
                                       {"along"},
                                       {"around"},
                                       {"towards"},
                                       {"toward"}};
const std::vector<Words> kAreas = {{"living", "room"}, {"dining", "room"}, {"laundry", "room"},
                                   {"family", "room"}, {"guest", "room"},  {"master", "bedroom"},
                                   {"kitchen"},        {"bedroom"},        {"bathroom"},
                                   {"garage"},         {"hallway"},        {"hall"},
                                   {"corridor"},       {"office"},         {"study"},
                                   {"basement"},       {"attic"},          {"patio"},
                                   {"porch"},          {"balcony"},        {"foyer"},
                                   {"entrance"},       {"entryway"},       {"closet"},
                                   {"upstairs"},       {"downstairs"},     {"lounge"},
                                   {"nursery"},        {"pantry"},         {"room"}};
// Activities and the object that serves them.
const std::vector<std::pair<Words, std::string>> kActivities = {
    {{"brush"}, "sink"},
    {{"wash", "hands"}, "sink"},
    {{"wash", "dishes"}, "sink"},
    {{"wash", "clothes"}, "washing machine"},
    {{"laundry"}, "washing machine"},
    {{"shower"}, "shower"},
    {{"bath"}, "bathtub"},
    {{"cook"}, "stove"},
    {{"bake"}, "oven"},
    {{"warm"}, "microwave"},
    {{"heat"}, "microwave"},
    {{"cold", "drink"}, "refrigerator"},
    {{"food"}, "refrigerator"},
    {{"sleep"}, "bed"},
    {{"nap"}, "bed"},
    {{"rest"}, "sofa"},
    {{"sit"}, "sofa"},
    {{"watch"}, "tv"},
    {{"read"}, "bookshelf"},
    {{"work"}, "desk"},
    {{"eat"}, "dining table"},
    {{"jacket"}, "coat rack"},
    {{"coat"}, "coat rack"},
    {{"shoes"}, "shoe rack"},
    {{"trash"}, "trash can"},
    {{"throw"}, "trash can"},
    {{"paper"}, "trash can"},
    {{"toilet"}, "toilet"},
    {{"pee"}, "toilet"},
    {{"hang"}, "hanger"},
    {{"charge"}, "outlet"},
    {{"exercise"}, "exercise equipment"}};
const std::set<std::string, std::less<>> kGeneric = {"object", "objects", "thing",     "things",
                                                     "item",   "items",   "something", "stuff"};
// Leading words of questions and commands, dropped before the target's noun phrase.
const std::set<std::string, std::less<>> kQuestionLead = {
    "what",     "where",     "which", "who",   "whose",    "how",     "many",    "much",  "is",
    "are",      "was",       "were",  "does",  "do",       "did",     "can",     "could", "should",
    "i",        "we",        "there", "color", "colour",   "colors",  "colours", "shape", "shapes",
    "material", "materials", "type",  "kind",  "sort",     "pattern", "size",    "brand", "number",
    "of",       "find",      "go",    "to",    "navigate", "locate",  "search",  "look",  "for",
    "me",       "please",    "show",  "any",   "it",       "s"};

Words Tokenise(std::string_view text, std::vector<size_t>* clause_ends) {
  Words words;
  std::string w;
  auto flush = [&] {
    if (!w.empty()) words.push_back(std::move(w));
    w.clear();
  };
  for (char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (std::isalnum(c)) {
      w.push_back(static_cast<char>(std::tolower(c)));
    } else if (ch == '\'') {
      flush();  // "what's" -> "what", "s"
    } else {
      flush();
      if (ch == '.' || ch == ',' || ch == '?' || ch == '!' || ch == ';' || ch == ':') {
        if (clause_ends->empty() || clause_ends->back() != words.size()) {
          clause_ends->push_back(words.size());
        }
      }
    }
  }
  flush();
  if (clause_ends->empty() || clause_ends->back() != words.size())
    clause_ends->push_back(words.size());
  return words;
}

// Length of `phrase` matched at words[i], or 0.
size_t MatchAt(const Words& words, size_t i, const std::vector<Words>& phrases) {
  for (const Words& p : phrases) {
    if (i + p.size() > words.size()) continue;
    if (std::equal(p.begin(), p.end(), words.begin() + static_cast<std::ptrdiff_t>(i)))
      return p.size();
  }
  return 0;
}

std::string Join(const Words& w, size_t from, size_t to) {
  std::string out;
  for (size_t i = from; i < to; ++i) {
    if (!out.empty()) out += ' ';
    out += w[i];
  }
  return out;
}

// The noun phrase starting at `i` (determiners and attributes skipped): its words end at a
// stop word, a relation, an area or the clause end. Returns the phrase and sets `end`.
std::string NounPhrase(const Words& w, size_t i, size_t clause_end, size_t* end,
                       std::vector<std::string>* attributes) {
  while (i < clause_end && kDeterminers.contains(w[i])) ++i;
  Words noun;
  if (i < clause_end && MatchAt(w, i, kAreas) > 0) {  // "in the living room": an area
    *end = i;
    return {};
  }
  for (; i < clause_end; ++i) {
    // A participle before the noun modifies it: "hanging clothes".
    const bool modifier = noun.empty() && w[i].size() > 4 && w[i].ends_with("ing");
    if ((kStops.contains(w[i]) && !modifier) || MatchAt(w, i, kRelations) > 0) break;
    if (!noun.empty() && MatchAt(w, i, kAreas) > 0) break;  // "mirror downstairs"
    if (kDeterminers.contains(w[i])) continue;
    if (kAttributes.contains(w[i])) {
      if (!noun.empty()) break;  // a predicate: "the rack is full", "rack full"
      if (attributes) attributes->push_back(w[i]);
      continue;
    }
    noun.push_back(w[i]);
  }
  *end = i;
  if (noun.size() > 3) noun.erase(noun.begin(), noun.end() - 3);
  return Join(noun, 0, noun.size());
}

bool IsAreaPhrase(const std::string& phrase) {
  for (const Words& a : kAreas) {
    if (phrase == Join(a, 0, a.size())) return true;
  }
  return false;
}

void AddUnique(std::vector<std::string>& v, const std::string& s) {
  if (!s.empty() && std::find(v.begin(), v.end(), s) == v.end()) v.push_back(s);
}

// Relative areas anywhere, added to `d`; the words they take are then not objects (true).
std::vector<bool> MarkAreas(const Words& w, Decomposition& d) {
  std::vector<bool> area_word(w.size(), false);
  for (size_t i = 0; i < w.size(); ++i) {
    if (const size_t n = MatchAt(w, i, kAreas); n > 0) {
      AddUnique(d.relative_areas, Join(w, i, i + n));
      for (size_t k = i; k < i + n; ++k) area_word[k] = true;
      i += n - 1;
    }
  }
  return area_word;
}

// The object a functional question asks for ("where can I ...", "where should I put ...",
// "which bin should I ..."): what its activity needs; empty for other questions.
std::string FunctionalTarget(const Words& w) {
  const bool functional =
      w.size() > 2 && (w[0] == "where" || w[0] == "which") &&
      std::find_if(w.begin(), w.begin() + std::min<size_t>(4, w.size()), [](const std::string& x) {
        return x == "can" || x == "should" || x == "could";
      }) != w.begin() + std::min<size_t>(4, w.size());
  if (!functional) return "";
  // Plurals match too: "jackets" is a jacket.
  Words singular = w;
  for (auto& x : singular) {
    if (x.size() > 3 && x.back() == 's') x.pop_back();
  }
  for (size_t i = 0; i < w.size(); ++i) {
    for (const auto& [words, object] : kActivities) {
      if (MatchAt(w, i, {words}) > 0 || MatchAt(singular, i, {words}) > 0) return object;
    }
  }
  return "";
}

// The first clause's noun phrase after its question lead and determiners, as the target
// with its attributes. "In which room is the X?": the area asked about is not the target.
void DirectTarget(const Words& w, size_t first_end, const std::vector<bool>& area_word,
                  Decomposition& d) {
  const auto asked_area = [&](size_t k) {
    return area_word[k] && k > 0 && (w[k - 1] == "which" || w[k - 1] == "what" || area_word[k - 1]);
  };
  size_t i = 0;
  if (first_end > 1 && (w[0] == "in" || w[0] == "on") && (w[1] == "which" || w[1] == "what")) {
    i = 1;
  }
  while (i < first_end &&
         (kQuestionLead.contains(w[i]) || kDeterminers.contains(w[i]) || asked_area(i))) {
    ++i;
  }
  size_t end = i;
  if (i < first_end && MatchAt(w, i, kRelations) == 0 && !area_word[i]) {
    d.target_object = NounPhrase(w, i, first_end, &end, &d.attributes);
  }
}

// Relative objects: noun phrases after relations, in every clause.
void RelativeObjects(const Words& w, const std::vector<size_t>& clause_ends,
                     const std::vector<bool>& area_word, Decomposition& d) {
  size_t clause_start = 0;
  for (const size_t ce : clause_ends) {
    for (size_t k = clause_start; k < ce; ++k) {
      const size_t n = MatchAt(w, k, kRelations);
      if (n == 0) continue;
      size_t end = k + n;
      if (end < ce && area_word[std::min(end, w.size() - 1)]) continue;
      const std::string np = NounPhrase(w, k + n, ce, &end, nullptr);
      if (!np.empty() && !IsAreaPhrase(np) && np != d.target_object && !kGeneric.contains(np)) {
        AddUnique(d.relative_objects, np);
      }
      k = std::max(k, end > 0 ? end - 1 : 0);
    }
    clause_start = ce;
  }
}

}  // namespace

bool IsArea(std::string_view phrase) { return IsAreaPhrase(std::string(phrase)); }

Decomposition DecomposeInstruction(std::string_view text) {
  Decomposition d;
  std::vector<size_t> clause_ends;
  const Words w = Tokenise(text, &clause_ends);
  if (w.empty()) return d;
  const std::vector<bool> area_word = MarkAreas(w, d);
  d.target_object = FunctionalTarget(w);
  if (d.target_object.empty()) DirectTarget(w, clause_ends.front(), area_word, d);
  RelativeObjects(w, clause_ends, area_word, d);
  // A generic or area target gives way to the first relative object.
  if (d.target_object.empty() || kGeneric.contains(d.target_object) ||
      IsAreaPhrase(d.target_object)) {
    if (!d.relative_objects.empty()) {
      d.target_object = d.relative_objects.front();
      d.relative_objects.erase(d.relative_objects.begin());
    } else if (IsAreaPhrase(d.target_object)) {
      d.target_object.clear();
    }
  }
  return d;
}

}  // namespace himm::server
