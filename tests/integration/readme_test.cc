// The README and the docs say what is true: the README's quickstart runs as written against a
// himmd and does what the text beside each command says; every configuration key the docs
// name exists; the himmctl table of docs/operations.md lists every command himmctl has.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../unit/test_util.h"
#include "harness.h"

namespace himm::testing {
namespace readme_test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kSource = HIMM_SOURCE_DIR;

// The first ```sh block after `heading`, its command lines (comments and blank lines left out).
std::vector<std::string> CommandsUnder(const std::string& text, const std::string& heading) {
  const size_t at = text.find(heading);
  EXPECT_NE(at, std::string::npos) << heading;
  const size_t open = text.find("```sh\n", at);
  const size_t close = text.find("```", open + 6);
  std::vector<std::string> out;
  std::istringstream block(text.substr(open + 6, close - open - 6));
  for (std::string line; std::getline(block, line);) {
    if (!line.empty() && line[0] != '#') out.push_back(line);
  }
  return out;
}

// A shell line's words, with "double-quoted" words kept whole.
std::vector<std::string> Words(const std::string& line) {
  std::vector<std::string> out;
  std::string word;
  bool quoted = false, any = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
      any = true;
    } else if (c == ' ' && !quoted) {
      if (any) out.push_back(word);
      word.clear();
      any = false;
    } else {
      word += c;
      any = true;
    }
  }
  if (any) out.push_back(word);
  return out;
}

bool StartsWith(const std::vector<uint8_t>& bytes, const std::vector<uint8_t>& magic) {
  return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
}

std::vector<uint8_t> FileBytes(const fs::path& path) {
  const std::string text = ReadTextFile(path.string());
  return {text.begin(), text.end()};
}

const std::vector<uint8_t> kPng = {0x89, 'P', 'N', 'G'};

TEST(ReadmeTest, TheQuickstartRunsAsWrittenAndDoesWhatItSays) {
  const std::string readme = ReadTextFile((kSource / "README.md").string());
  const std::vector<std::string> lines = CommandsUnder(readme, "## Quickstart");
  ASSERT_GE(lines.size(), 15u);
  TempDir tmp;
  // The commands write their files into the working directory, as they would in a checkout.
  ASSERT_EQ(chdir(tmp.path().c_str()), 0);
  const wire::DdsOptions dds = IsolatedDds();
  Himmd server(tmp.file("himm.db"), dds);
  server.Start();

  // Run as written, but for this test's DDS options after himmctl's name, the shipped
  // recordings' path in the checkout, and the export's directory inside the test's own.
  std::map<std::string, ProcessResult> ran;  // by the README line
  for (const std::string& line : lines) {
    std::vector<std::string> words = Words(line);
    ASSERT_EQ(words.front(), "./build/client/himmctl/himmctl") << line;
    std::vector<std::string> args = DdsArgs(dds, true);
    for (size_t i = 1; i < words.size(); ++i) {
      std::string w = words[i];
      if (w.rfind("tests/data/", 0) == 0) w = (kSource / w).string();
      if (w == "/tmp/room-copy") w = tmp.file("room-copy");
      args.push_back(w);
    }
    ProcessResult r = himm::Run(HIMMCTL_BIN, args, 120000);
    EXPECT_EQ(r.exit_code, 0) << line << "\n" << r.out << r.err;
    ran[line] = std::move(r);
  }
  auto out = [&](const std::string& part) -> const std::string& {
    for (const auto& [line, r] : ran) {
      if (line.find(part) != std::string::npos) return r.out;
    }
    ADD_FAILURE() << "no quickstart line has " << part;
    static const std::string none;
    return none;
  };

  EXPECT_NE(out("himmctl episodes list").find("room-train-0001"), std::string::npos);
  const json listed = json::parse(out("--json episodes list"));
  ASSERT_EQ(listed.size(), 1u) << listed;
  EXPECT_EQ(listed[0]["outcome"]["success"], false) << "white is not red";
  EXPECT_NE(out("episodes show room-train-0001").find("answer        white"), std::string::npos);
  EXPECT_TRUE(StartsWith(FileBytes("out.jpg"), {0xFF, 0xD8})) << "the stored colour image";
  EXPECT_NE(out("status --check").find("integrity     ok"), std::string::npos);
  EXPECT_TRUE(StartsWith(FileBytes("map.png"), kPng));
  EXPECT_NE(out("query \"where is the fridge?\"").find("refrigerator"), std::string::npos);
  EXPECT_TRUE(StartsWith(FileBytes("evidence.png"), kPng));
  EXPECT_NE(out("recall --episode room-live-0002").find("room-train-0001"), std::string::npos)
      << "the second robot recalls the first one's episode";
  EXPECT_TRUE(StartsWith(FileBytes("pruned/current.png"), kPng));
  EXPECT_NE(out("objects list synthetic-room").find("uncertain"), std::string::npos);
  EXPECT_NE(out("objects show 1").find("refrigerator"), std::string::npos)
      << "the text says instance 1 is the refrigerator";
  EXPECT_TRUE(StartsWith(FileBytes("fridge.png"), kPng));
  // The rules steps yield rules: the wrong answer's, given for the question asked.
  const ProcessResult rules = Himmctl(dds, {"--json", "rules", "list"});
  ASSERT_EQ(rules.exit_code, 0) << rules.err;
  EXPECT_FALSE(json::parse(rules.out).empty()) << "rules extract stored no rule";
  EXPECT_NE(out("rules query").find("Rules from past experience"), std::string::npos)
      << out("rules query");
  // Two episodes begun, one ended, rules added.
  const std::string events = out("watch --count 4");
  EXPECT_EQ(std::count(events.begin(), events.end(), '\n'), 4) << events;
  for (const char* kind : {"episode_begun", "episode_ended", "rules_added"}) {
    EXPECT_NE(events.find(kind), std::string::npos) << events;
  }
  EXPECT_TRUE(fs::exists(tmp.path() / "room-copy" / "episode.json"));
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  ASSERT_EQ(chdir(kSource.c_str()), 0);
}

// Every `section.key` the docs and the README name is a key of himmd's configuration.
TEST(ReadmeTest, EveryConfigurationKeyTheDocsNameExists) {
  const ProcessResult printed = himm::Run(HIMMD_BIN, {"--print-config"});
  ASSERT_EQ(printed.exit_code, 0) << printed.err;
  std::set<std::string> keys, sections;
  std::string section;
  std::istringstream config(printed.out);
  for (std::string line; std::getline(config, line);) {
    if (line.empty() || line[0] == '-' || line[0] == '#') continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    if (line[0] != ' ') {
      section = line.substr(0, colon);
      sections.insert(section);
    } else if (line.rfind("  ", 0) == 0 && line[2] != ' ' && line[2] != '-') {
      keys.insert(section + "." + line.substr(2, colon - 2));
    }
  }
  ASSERT_GT(keys.size(), 100u);
  std::string alternatives;
  for (const std::string& s : sections) alternatives += (alternatives.empty() ? "" : "|") + s;
  // `section.key`, alone in its backticks or followed by "=", ":" or a space.
  const std::regex named("`((?:" + alternatives + ")\\.[a-z0-9_]+)(?:`|[=: ])");
  const std::regex file_name(R"(.*\.(cc|h|md|py|sh|json|yaml|png|db|txt|proto|idl|msg|srv))");
  int checked = 0;
  std::vector<fs::path> files = {kSource / "README.md"};
  for (const auto& entry : fs::directory_iterator(kSource / "docs")) {
    if (entry.path().extension() == ".md") files.push_back(entry.path());
  }
  for (const fs::path& file : files) {
    const std::string text = ReadTextFile(file.string());
    for (auto m = std::sregex_iterator(text.begin(), text.end(), named);
         m != std::sregex_iterator(); ++m) {
      if (std::regex_match((*m)[1].str(), file_name)) continue;  // objects.cc is a source file
      ++checked;
      EXPECT_TRUE(keys.contains((*m)[1].str()))
          << file.filename() << " names `" << (*m)[1].str() << "`, which himmd has no key for";
    }
  }
  EXPECT_GT(checked, 50);
}

// docs/operations.md's himmctl table has a row for every command himmctl's --help lists.
TEST(ReadmeTest, TheHimmctlTableListsEveryCommand) {
  const std::string operations = ReadTextFile((kSource / "docs/operations.md").string());
  auto commands = [](const std::vector<std::string>& args) {
    const ProcessResult help = himm::Run(HIMMCTL_BIN, args);
    EXPECT_EQ(help.exit_code, 0) << help.err;
    std::vector<std::string> names;
    const size_t at = help.out.find("Subcommands:\n");
    EXPECT_NE(at, std::string::npos) << help.out;
    std::istringstream rows(help.out.substr(at + 13));
    for (std::string row; std::getline(rows, row) && row.rfind("  ", 0) == 0;) {
      std::istringstream words(row);
      std::string name;
      words >> name;
      names.push_back(name);
    }
    return names;
  };
  const std::set<std::string> groups = {"episodes",  "observations", "map",
                                        "frontiers", "rules",        "objects"};
  int rows = 0;
  for (const std::string& top : commands({"--help"})) {
    std::vector<std::string> full;
    if (groups.contains(top)) {
      for (const std::string& sub : commands({top, "--help"})) full.push_back(top + " " + sub);
    } else {
      full.push_back(top);
    }
    for (const std::string& c : full) {
      ++rows;
      EXPECT_TRUE(operations.find("| `" + c + " ") != std::string::npos ||
                  operations.find("| `" + c + "`") != std::string::npos)
          << "docs/operations.md has no row for himmctl " << c;
    }
  }
  EXPECT_GE(rows, 25);
}

}  // namespace
}  // namespace readme_test
}  // namespace himm::testing
