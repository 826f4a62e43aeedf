// himm-bench-ablation: the simulated counterpart of HIMM's ablation (paper, Table 3). For each
// seed, a fleet runs the training houses with no memory and rules are extracted; then the
// same test houses are run four times from that database — no memory, episodic only,
// semantic only, both — and success, SPL, answer accuracy and answer x SPL are compared over
// seeds with 95% confidence intervals. Writes a Markdown report and PNG plots.
//
//   himm-bench-ablation --seeds 5 --out bench-ablation --table docs/results-table.md --plots docs

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "bench_util.h"
#include "himm/common/clock.h"
#include "himm/common/logging.h"
#include "himm/sim/fleet.h"

namespace {

using namespace himm;
namespace fs = std::filesystem;

struct Condition {
  std::string name;
  bool episodic, semantic;
};
const std::vector<Condition> kConditions = {{"none", false, false},
                                            {"episodic", true, false},
                                            {"semantic", false, true},
                                            {"both", true, true}};

struct Metrics {
  double success = 0, spl = 0, answer = 0, answer_spl = 0;
  double goat = 0, eqa = 0;  // tasks
  double recalled = 0;       // share of tasks that navigated to a recalled target
  double stale = 0;          // share of the recalled targets that were not there (truth)
  double given_up = 0;       // share of those tasks that gave a recalled target up
};

Metrics Measure(const std::vector<sim::SubtaskReport>& reports) {
  Metrics m;
  double goals = 0;  // recalled targets driven to
  for (const auto& r : reports) {
    if (r.task.kind == TaskKind::kGoat) {
      m.goat += 1;
      m.success += r.score.success;
      m.spl += r.score.spl;
    } else {
      m.eqa += 1;
      m.answer += r.score.correct;
      m.answer_spl += r.score.answer_spl;
    }
    m.recalled += r.recall_goal;
    m.given_up += r.recall_goal && r.recall_stale;
    for (const std::string& truth : r.recall_truth) {
      goals += 1;
      m.stale += truth != "there";
    }
  }
  if (m.recalled > 0) m.given_up /= m.recalled;
  if (goals > 0) m.stale /= goals;
  if (m.goat > 0) {
    m.success /= m.goat;
    m.spl /= m.goat;
  }
  if (m.eqa > 0) {
    m.answer /= m.eqa;
    m.answer_spl /= m.eqa;
  }
  if (!reports.empty()) m.recalled /= static_cast<double>(reports.size());
  return m;
}

using Getter = double Metrics::*;
const std::vector<std::pair<std::string, Getter>> kMetrics = {
    {"Success", &Metrics::success},
    {"SPL", &Metrics::spl},
    {"Answer accuracy", &Metrics::answer},
    {"Answer x SPL", &Metrics::answer_spl}};

std::string Pct(const sim::Estimate& e) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.1f ± %.1f", 100 * e.mean, 100 * e.half_width);
  return buf;
}

sim::Estimate Over(const std::vector<Metrics>& per_seed, Getter g) {
  std::vector<double> v;
  for (const Metrics& m : per_seed) v.push_back(m.*g);
  return sim::MeanCi(v);
}

// Paired difference to "none" over seeds.
sim::Estimate Gain(const std::vector<Metrics>& with, const std::vector<Metrics>& none, Getter g) {
  std::vector<double> v;
  for (size_t i = 0; i < with.size() && i < none.size(); ++i) v.push_back(with[i].*g - none[i].*g);
  return sim::MeanCi(v);
}

// One bar chart per metric: the four conditions with 95% intervals.
void Plot(const std::map<std::string, std::vector<Metrics>>& by, const std::string& file) {
  const int panel_w = 300, panel_h = 260, margin = 40;
  cv::Mat img(panel_h + 2 * margin, static_cast<int>(kMetrics.size()) * panel_w + margin, CV_8UC3,
              cv::Scalar(255, 255, 255));
  const cv::Scalar colours[] = {{150, 150, 150}, {200, 120, 40}, {60, 160, 60}, {40, 40, 200}};
  for (size_t m = 0; m < kMetrics.size(); ++m) {
    const int x0 = margin + static_cast<int>(m) * panel_w, y0 = margin, h = panel_h - 40;
    cv::putText(img, kMetrics[m].first + " (%)", {x0, y0 - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.55,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::line(img, {x0, y0 + h}, {x0 + panel_w - 40, y0 + h}, cv::Scalar(0, 0, 0));
    for (int t = 0; t <= 100; t += 25) {
      const int y = y0 + h - h * t / 100;
      cv::line(img, {x0 - 4, y}, {x0 + panel_w - 40, y}, cv::Scalar(225, 225, 225));
      cv::putText(img, std::to_string(t), {x0 - 30, y + 4}, cv::FONT_HERSHEY_PLAIN, 0.9,
                  cv::Scalar(80, 80, 80));
    }
    for (size_t c = 0; c < kConditions.size(); ++c) {
      const auto it = by.find(kConditions[c].name);
      if (it == by.end()) continue;
      const sim::Estimate e = Over(it->second, kMetrics[m].second);
      const int bx = x0 + 10 + static_cast<int>(c) * 62, bw = 48;
      const int top = y0 + h - static_cast<int>(h * e.mean);
      cv::rectangle(img, {bx, top}, {bx + bw, y0 + h}, colours[c], cv::FILLED);
      const int lo = y0 + h - static_cast<int>(h * std::max(0.0, e.mean - e.half_width));
      const int hi = y0 + h - static_cast<int>(h * std::min(1.0, e.mean + e.half_width));
      cv::line(img, {bx + bw / 2, lo}, {bx + bw / 2, hi}, cv::Scalar(0, 0, 0), 2);
      cv::line(img, {bx + bw / 2 - 6, lo}, {bx + bw / 2 + 6, lo}, cv::Scalar(0, 0, 0), 2);
      cv::line(img, {bx + bw / 2 - 6, hi}, {bx + bw / 2 + 6, hi}, cv::Scalar(0, 0, 0), 2);
      const cv::Size text =
          cv::getTextSize(kConditions[c].name, cv::FONT_HERSHEY_PLAIN, 0.85, 1, nullptr);
      cv::putText(img, kConditions[c].name,
                  {bx + bw / 2 - text.width / 2, y0 + h + 16 + 14 * static_cast<int>(c % 2)},
                  cv::FONT_HERSHEY_PLAIN, 0.85, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
  }
  cv::imwrite(file, img);
}

// The test records a fleet run left (results.jsonl).
Result<std::vector<sim::SubtaskReport>> ReadRecords(const std::string& file) {
  std::ifstream in(file);
  if (!in) return Status::NotFound("no records at " + file);
  std::vector<sim::SubtaskReport> out;
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    auto r = sim::ReportFromJson(nlohmann::json::parse(line));
    if (!r.ok()) return r.status();
    if (r->plan.split == Split::kTest) out.push_back(std::move(*r));
  }
  return out;
}

void RemoveDatabase(const std::string& db) {
  for (const char* suffix : {"", "-wal", "-shm"}) {
    std::error_code ec;
    fs::remove(db + suffix, ec);
  }
}

void CopyDatabase(const std::string& from, const std::string& to) {
  RemoveDatabase(to);
  for (const char* suffix : {"", "-wal", "-shm"}) {
    std::error_code ec;
    if (fs::exists(from + suffix)) fs::copy_file(from + suffix, to + suffix, ec);
  }
}

// One ablation: the conditions over seeds, and the metrics gathered.
struct Ablation {
  std::string program;
  sim::FleetOptions base;
  std::vector<Condition> selected;
  std::vector<std::string> settings;  // --himmd-set for the test phases
  bool needs_rules = false;           // a condition uses semantic memory
  int64_t t0 = 0;
  std::map<std::string, std::vector<Metrics>> by;  // per condition, one per seed
  std::map<std::string, std::vector<sim::SubtaskReport>> pooled;

  void Add(const std::string& condition, const std::vector<sim::SubtaskReport>& reports) {
    by[condition].push_back(Measure(reports));
    pooled[condition].insert(pooled[condition].end(), reports.begin(), reports.end());
  }

  // The records an earlier run left for `seed`.
  void ReadSeed(const std::string& dir, uint64_t seed) {
    for (const Condition& c : selected) {
      auto r = ReadRecords(dir + "/" + c.name + "/results.jsonl");
      if (!r.ok()) {
        bench::Die(program.c_str(), "reading the records of seed " + std::to_string(seed),
                   r.status());
      }
      Add(c.name, *r);
    }
  }

  // Training (when rules are needed) into train.db, then each condition on a copy of it.
  void RunSeed(const std::string& dir, uint64_t seed) {
    fs::create_directories(dir);
    const std::string train_db = dir + "/train.db";
    RemoveDatabase(train_db);
    if (needs_rules) Train(dir, seed, train_db);
    for (const Condition& c : selected) {
      const std::string db = dir + "/" + c.name + ".db";
      CopyDatabase(train_db, db);
      sim::FleetOptions t = base;
      t.seed = seed;
      t.out_dir = dir + "/" + c.name;
      t.train = false;
      t.agent.episodic = c.episodic;
      t.agent.semantic = c.semantic;
      const std::string log = dir + "/himmd-" + c.name + ".log";
      auto server = sim::ServeDatabase(HIMMD_BIN, db, t.dds, log, settings);
      if (!server.ok()) bench::Die(program.c_str(), "himmd", server.status());
      auto r = sim::RunFleet(t);
      if (!r.ok()) {
        bench::Die(program.c_str(), c.name + ", seed " + std::to_string(seed), r.status());
      }
      if (Status st = sim::StopServing(**server, log); !st.ok()) {
        bench::Die(program.c_str(), "himmd", st);
      }
      Add(c.name, r->test);
      const Metrics& m = by[c.name].back();
      std::printf(
          "seed %llu %-9s success %5.1f  SPL %5.1f  answer %5.1f  answer*SPL %5.1f  (%g GOAT, %g "
          "EQA; %.0f s so far)\n",
          static_cast<unsigned long long>(seed), c.name.c_str(), 100 * m.success, 100 * m.spl,
          100 * m.answer, 100 * m.answer_spl, m.goat, m.eqa,
          static_cast<double>(SystemClock().MonotonicNs() - t0) * 1e-9);
      std::fflush(stdout);
    }
  }

  void Train(const std::string& dir, uint64_t seed, const std::string& train_db) {
    sim::FleetOptions o = base;
    o.seed = seed;
    o.out_dir = dir + "/train";
    o.test = false;
    auto server = sim::ServeDatabase(HIMMD_BIN, train_db, o.dds, dir + "/himmd-train.log");
    if (!server.ok()) bench::Die(program.c_str(), "himmd", server.status());
    auto r = sim::RunFleet(o);
    if (!r.ok()) bench::Die(program.c_str(), "training, seed " + std::to_string(seed), r.status());
    if (Status st = sim::StopServing(**server, dir + "/himmd-train.log"); !st.ok()) {
      bench::Die(program.c_str(), "himmd", st);
    }
    std::printf("seed %llu: %zu training tasks, %u rules added, %u merged",
                static_cast<unsigned long long>(seed), r->train.size(), r->rules_added,
                r->rules_merged);
    if (o.validate_rules) {
      std::printf("; place rules cross-validated: %u kept, %u dropped (%s/rule-verdicts.jsonl)",
                  r->rules_kept, r->rules_dropped, o.out_dir.c_str());
    }
    if (!r->trial.empty()) {
      std::printf(
          "; tried in held-out houses: %u kept, %u dropped, %u untried "
          "(%s/rule-trials.jsonl)",
          r->trial_kept, r->trial_dropped, r->trial_untried, o.out_dir.c_str());
    }
    std::printf("\n");
    std::fflush(stdout);
  }

  // The Markdown tables: each condition's metrics, and the paired gains over no memory.
  std::string Tables(int seeds, bool report_only, double seconds) {
    std::ostringstream md;
    md << "| memory | Success | SPL | Answer accuracy | Answer × SPL | recalled target | stale "
          "recalled target | recalled target given up |\n|---|---|---|---|---|---|---|---|\n";
    for (const Condition& c : selected) {
      md << "| " << c.name;
      for (const auto& [name, g] : kMetrics) md << " | " << Pct(Over(by[c.name], g));
      for (Getter g : {&Metrics::recalled, &Metrics::stale, &Metrics::given_up})
        md << " | " << Pct(Over(by[c.name], g));
      md << " |\n";
    }
    if (by.contains("none") && selected.size() > 1) {
      md << "\nPaired gain over no memory (same seeds, houses and tasks), percentage points:\n\n"
            "| memory | Success | SPL | Answer accuracy | Answer × SPL |\n|---|---|---|---|---|\n";
    }
    for (const Condition& c : selected) {
      if (c.name == "none" || !by.contains("none")) continue;
      md << "| " << c.name;
      for (const auto& [name, g] : kMetrics) md << " | " << Pct(Gain(by[c.name], by["none"], g));
      md << " |\n";
    }
    const Metrics pooled_none = Measure(pooled[selected.front().name]);
    md << "\nPer seed: " << base.test_houses << " test houses × " << base.episodes_per_house
       << " episodes (" << pooled_none.goat / seeds << " GOAT subtasks and "
       << pooled_none.eqa / seeds << " EQA questions on average)";
    if (needs_rules) {
      md << ", after " << base.train_houses << " training houses × " << base.episodes_per_house
         << " episodes";
    }
    md << ". " << seeds << " seeds, recall K = " << base.agent.recall_k
       << ", objects move with probability " << base.move_probability << " between episodes";
    if (!report_only) md << ", " << static_cast<int>(seconds) << " s";
    md << ".\n\nA recalled target is stale when, in the house's truth, no target of the task stood "
          "within "
       << sim::kRecallTruthRadius
       << " m of it (moved, another instance, or never there); it is given up when the "
          "robot reached it and did not find the target there.\n";
    return md.str();
  }
};

// The command line: the run's shape (into the Ablation's FleetOptions) and what to write.
struct Args {
  int seeds = 5;
  uint64_t first_seed = 1;
  std::string out = "bench-ablation", table_file, plots_dir;
  std::vector<std::string> conditions;
  bool no_rule_validation = false, no_rule_trials = false, report_only = false;

  void Add(CLI::App& app, Ablation& run) {
    sim::FleetOptions& base = run.base;
    base.train_houses = 4;
    base.test_houses = 4;
    base.episodes_per_house = 4;
    base.pngs = false;
    app.add_option("--seeds", seeds, "Seeds (default 5)")->check(CLI::Range(2, 100));
    app.add_option("--first-seed", first_seed, "First seed (default 1)");
    app.add_option("--robots", base.robots, "Robot processes (default 2)");
    app.add_option("--train-houses", base.train_houses, "Training houses per seed (default 4)");
    app.add_option("--test-houses", base.test_houses, "Test houses per seed (default 4)");
    app.add_option("--episodes", base.episodes_per_house, "Episodes per house (default 4)");
    app.add_option("--max-steps", base.agent.max_steps, "Step budget per task (default 150)");
    app.add_option("--move-probability", base.move_probability,
                   "Chance that a movable object moves between two episodes of a house (default "
                   "0.2)")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option("--clock-epoch-ns", base.clock_epoch_ns,
                   "The simulated clock at each house's first episode, UNIX ns (default: "
                   "from the wall clock); fixed, two runs of one build write the same bytes");
    app.add_option("--out", out, "Working directory (default bench-ablation)");
    app.add_option("--table", table_file, "Write the Markdown tables here");
    app.add_option("--plots", plots_dir, "Write ablation.png here (e.g. docs)");
    app.add_option("--conditions", conditions, "Run only these of none, episodic, semantic, both");
    app.add_flag("--no-rule-validation", no_rule_validation,
                 "Keep every extracted rule (default: drop the place rules that did not hold in a "
                 "training house left out)");
    app.add_flag("--no-rule-trials", no_rule_trials,
                 "Do not try the rules in held-out training houses (default: drop the rules whose "
                 "decisions cost SPL in a training house held out of their training)");
    app.add_option("--recall-k", base.agent.recall_k, "K of the test robots' episodic recall")
        ->capture_default_str();
    app.add_option("--himmd-set", run.settings,
                   "KEY=VALUE for the test phases' himmd (repeatable), "
                   "e.g. episodic.frontier_rule=within");
    app.add_flag("--report-only", report_only,
                 "Run nothing: tabulate and plot the records an earlier run left in --out");
  }
};

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-bench-ablation", "warn");
  CLI::App app{"himm-bench-ablation: memory ablation on simulated houses"};
  Ablation run;
  Args args;
  args.Add(app, run);
  CLI11_PARSE(app, argc, argv);
  const auto& [seeds, first_seed, out, table_file, plots_dir, conditions, no_rule_validation,
               no_rule_trials, report_only] = args;
  sim::FleetOptions& base = run.base;

  base.validate_rules = !no_rule_validation;
  base.trial_rules = !no_rule_trials;
  run.program = argv[0];
  for (const Condition& c : kConditions) {
    if (conditions.empty() ||
        std::find(conditions.begin(), conditions.end(), c.name) != conditions.end()) {
      run.selected.push_back(c);
    }
  }
  if (run.selected.empty()) {
    std::fprintf(stderr, "%s: --conditions names none of none, episodic, semantic, both\n",
                 run.program.c_str());
    return 2;
  }
  // Rules are extracted only when a condition uses them.
  run.needs_rules = std::any_of(run.selected.begin(), run.selected.end(),
                                [](const Condition& c) { return c.semantic; });
  base.robot_program = HIMM_SIM_BIN;
  fs::create_directories(out);
  base.dds = bench::LoopbackDds();

  run.t0 = SystemClock().MonotonicNs();
  for (int s = 0; s < seeds; ++s) {
    const uint64_t seed = first_seed + static_cast<uint64_t>(s);
    const std::string dir = out + "/seed-" + std::to_string(seed);
    if (report_only) {
      run.ReadSeed(dir, seed);
    } else {
      run.RunSeed(dir, seed);
    }
  }
  const double seconds = static_cast<double>(SystemClock().MonotonicNs() - run.t0) * 1e-9;
  const std::string md = run.Tables(seeds, report_only, seconds);
  std::printf("\n%s", md.c_str());
  if (!plots_dir.empty()) {
    fs::create_directories(plots_dir);
    Plot(run.by, plots_dir + "/ablation.png");
    std::printf("plot: %s/ablation.png\n", plots_dir.c_str());
  }
  if (!table_file.empty()) {
    std::ofstream(table_file) << md;
    std::printf("tables: %s\n", table_file.c_str());
  }
  return 0;
}
