// The built-in instruction parser on hand-made cases, on a labelled sample of the real A-EQA
// questions, and on every GOAT-Bench goal description (whose category labels the target).

#include "himm/server/decomposition.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace himm::server {
namespace decomposition_test {
namespace {

namespace fs = std::filesystem;

TEST(DecompositionTest, SplitsTargetRelativeObjectsAndAreas) {
  auto d = DecomposeInstruction("What color is the vase on the table in the living room?");
  EXPECT_EQ(d.target_object, "vase");
  EXPECT_EQ(d.relative_objects, std::vector<std::string>{"table"});
  EXPECT_EQ(d.relative_areas, std::vector<std::string>{"living room"});

  d = DecomposeInstruction("What is to the left of the staircase?");
  EXPECT_EQ(d.target_object, "staircase") << "the anchor is what the robot must find";

  d = DecomposeInstruction("Where can I brush my teeth?");
  EXPECT_EQ(d.target_object, "sink");

  d = DecomposeInstruction(
      "wooden dresser with a mirror on it. it is located to the right of the hunting trophy, "
      "above the staircase handrail, and next to the shelf.");
  EXPECT_EQ(d.target_object, "dresser");
  EXPECT_EQ(d.attributes, std::vector<std::string>{"wooden"});
  for (const char* rel : {"hunting trophy", "staircase handrail", "shelf"}) {
    EXPECT_NE(std::find(d.relative_objects.begin(), d.relative_objects.end(), rel),
              d.relative_objects.end())
        << rel;
  }
  EXPECT_TRUE(DecomposeInstruction("").target_object.empty());
}

TEST(DecompositionTest, TheRoomAskedAboutIsNotTheTarget) {
  auto d = DecomposeInstruction("In which room is the laundry basket?");
  EXPECT_EQ(d.target_object, "laundry basket");
  d = DecomposeInstruction("Which room is the toilet in?");
  EXPECT_EQ(d.target_object, "toilet");
  d = DecomposeInstruction("What colour is the coffee table in the living room?");
  EXPECT_EQ(d.target_object, "coffee table");
  EXPECT_EQ(d.relative_areas, std::vector<std::string>{"living room"});
}

// A-EQA questions with the target a robot must find to answer them, labelled by hand.
const std::vector<std::pair<const char*, const char*>> kLabelledAeqa = {
    {"What is the white object on the wall above the TV?", "wall"},
    {"Is there room on the dining table to eat?", "dining table"},
    {"Is the front door open?", "front door"},
    {"What shape are the door knobs?", "door knobs"},
    {"What is to the left of the staircase?", "staircase"},
    {"What color is the car?", "car"},
    {"What material is the floor?", "floor"},
    {"What is on the top shelf to the right side of the garage?", "top shelf"},
    {"What type of car is in the garage?", "car"},
    {"Which bin should I put paper in?", "trash can"},
    {"What is the object to the left of the bed?", "bed"},
    {"What shape is the mirror?", "mirror"},
    {"What color is the bed comforter?", "bed comforter"},
    {"Where is the orange painting?", "painting"},
    {"What is above the red couch?", "couch"},
    {"Where can I brush my teeth?", "sink"},
    {"What is to the left of the mirror downstairs?", "mirror"},
    {"What is on the center of the ceiling in the living room?", "center"},
    {"Are the ceiling lights in the living room turned on?", "ceiling lights"},
    {"Where should I put my jackets and shoes?", "coat rack"},
    {"Where is the blue cabinet?", "cabinet"},
    {"What cartoon animal is painted on the wall?", "cartoon animal"},
    {"What color are the flowers on the black table downstairs?", "flowers"},
    {"What color is the jacket on the clothes hangar?", "jacket"},
    {"What is to the left of the dining table?", "dining table"},
    {"Is the cloth hanger rack full?", "cloth hanger rack"},
    {"Where can I put my jacket?", "coat rack"},
    {"What is the color of the walls in the bedroom?", "walls"},
    {"Where is the full body mirror?", "body mirror"},
    {"What color pattern is on the pillow on the black couch?", "pillow"},
    {"Are the curtains to the patio door open?", "curtains"},
    {"Where is the bongo?", "bongo"},
};

// Held out: labelled after the parser's rules were frozen, never used to tune them.
const std::vector<std::pair<const char*, const char*>> kHeldOutAeqa = {
    {"What is next to the posters on the wall in the staircase?", "posters"},
    {"Are all of the bulbs in the ceiling fan over the dining room table lit?", "bulbs"},
    {"Where is the large green plant?", "plant"},
    {"what color is the picture frame", "picture frame"},
    {"are there objects on top of the blue drawer ", "drawer"},
    {"where can I store clothes", "wardrobe"},
    {"on which floor is the washing machine", "washing machine"},
    {"what is the object to the right of the TV", "tv"},
    {"what color are the bed covers", "bed covers"},
    {"what is above the right bed", "bed"},
    {"what is the pink object on the bed", "bed"},
    {"what is on top of the drawer in the bedroom", "drawer"},
    {"is the door to the balcony open or closed", "door"},
    {"where are chairs to sit", "chairs"},
    {"Where is the picture of the flowers?", "picture"},
    {"Where is the light purple flower painting?", "flower painting"},
    {"What can be seen through the window in the living room?", "window"},
    {"Where is the fireplace?", "fireplace"},
    {"What is in the right corner of the room downstairs?", "corner"},
    {"Is the china cabinet full?", "china cabinet"},
    {"What color is the chest surrounded by sofas?", "chest"},
    {"Where is the white sofa?", "sofa"},
    {"Can another cookie jar fit on the cookie jar shelf?", "cookie jar shelf"},
};

// Share of `sample` whose target the parser gets exactly right; prints the misses.
double Accuracy(const std::vector<std::pair<const char*, const char*>>& sample, const char* name) {
  int right = 0;
  for (const auto& [question, target] : sample) {
    const auto d = DecomposeInstruction(question);
    if (d.target_object == target) {
      ++right;
    } else {
      std::cout << "  miss: \"" << question << "\" -> \"" << d.target_object << "\", labelled \""
                << target << "\"\n";
    }
  }
  const double accuracy = static_cast<double>(right) / static_cast<double>(sample.size());
  std::cout << name << ": target right for " << right << " of " << sample.size() << " ("
            << 100 * accuracy << "%)\n";
  return accuracy;
}

std::string Head(const std::string& phrase) {
  const auto space = phrase.rfind(' ');
  return space == std::string::npos ? phrase : phrase.substr(space + 1);
}

TEST(DecompositionTest, FindsTheTargetOfRealAeqaQuestions) {
  // The development sample guided the rules; the held-out one says how well they carry over.
  EXPECT_GE(Accuracy(kLabelledAeqa, "A-EQA development sample"), 0.9);
  EXPECT_GE(Accuracy(kHeldOutAeqa, "A-EQA held-out sample"), 0.6);
}

TEST(DecompositionTest, FindsTheTargetOfGoatBenchDescriptions) {
  const fs::path file =
      fs::path(HIMM_SOURCE_DIR) / "tests/data/benchmarks/goat_bench_val_unseen_tasks.json";
  ASSERT_TRUE(fs::exists(file)) << file;
  std::ifstream in(file);
  const auto root = nlohmann::json::parse(in);
  int total = 0, right = 0;
  for (const auto& [scene, data] : root["scenes"].items()) {
    for (const auto& goal : data["goals"]) {
      if (!goal.contains("lang_desc") || goal["lang_desc"].is_null()) continue;
      const std::string category = goal["category"];
      const auto d = DecomposeInstruction(goal["lang_desc"].get<std::string>());
      ++total;
      // Right when the target names the category: equal, or the same head noun.
      if (d.target_object == category || Head(d.target_object) == Head(category)) {
        ++right;
      } else if (total - right <= 8) {
        std::cout << "  miss: \"" << goal["lang_desc"].get<std::string>() << "\" -> \""
                  << d.target_object << "\", category \"" << category << "\"\n";
      }
    }
  }
  ASSERT_GT(total, 100);
  const double accuracy = static_cast<double>(right) / total;
  std::cout << "GOAT-Bench descriptions: target names the category for " << right << " of " << total
            << " (" << 100 * accuracy << "%)\n";
  EXPECT_GE(accuracy, 0.8);
}

}  // namespace
}  // namespace decomposition_test
}  // namespace himm::server
