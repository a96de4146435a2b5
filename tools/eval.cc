// tools/eval.cc: Evaluate in steps: the protocol's items, one analysis of
// every file, the folds, the search of every query by every method, and the
// metrics over the ranked lists.
#include "tools/eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>

#include "tools/common.h"

namespace kinematch::tools {

namespace {

struct Item {
  InputFile input;
  std::string performer;
};

struct Fold {
  std::vector<int> db;       // item indices
  std::vector<int> queries;  // item indices
};

// What one method returned for one query.
struct Ranked {
  std::vector<bool> relevant;  // per hit, best first
  int total_relevant = 0;      // relevant motions in the query's database
  int64_t cells = 0;
  double ms = 0;
  std::vector<int> top10;  // motion ids of the first 10 hits
};

// Per method, every query's outcome, in query order.
struct Outcomes {
  std::vector<Ranked> exhaustive, two_level;
};

// The protocol's files, from root/labels.csv, labelled by their name.
Status CollectItems(const EvalConfig& config, std::vector<Item>* items) {
  std::vector<InputFile> all;
  if (Status s = CollectInputs({config.root + "/labels.csv"}, config.root, &all);
      !s.ok()) {
    return s;
  }
  for (const InputFile& in : all) {
    const bool hdm = in.name.rfind("hdm05/train/", 0) == 0;
    const bool b2 = in.name.find("/dataset-2_") != std::string::npos;
    if ((config.protocol == "hdm05-xsubject" && hdm) ||
        (config.protocol == "bandai2-content" && b2)) {
      Item it;
      it.input = in;
      it.input.label = GuessLabel(in.name);
      it.performer = GuessPerformer(in.name);
      items->push_back(std::move(it));
    }
  }
  if (items->empty()) {
    return Status::NotFound("no files of " + config.protocol + " under " +
                            config.root);
  }
  if (!std::filesystem::exists((*items)[0].input.path)) {
    return Status::NotFound((*items)[0].input.path +
                            " is missing: unpack the archives first (" +
                            config.root +
                            "/unpack_all.sh TARGET, then --root TARGET)");
  }
  return Status::Ok();
}

// Analyses every item once (analysis does not depend on the database);
// (*item_motion)[i] is item i's id in *whole, or -1 when it failed.
Status AnalyseItems(const EvalConfig& config, const std::vector<Item>& items,
                    std::unique_ptr<Database>* whole,
                    std::vector<int>* item_motion, EvalResult* result) {
  std::vector<InputFile> inputs;
  for (const Item& it : items) inputs.push_back(it.input);
  BuildReport report;
  StatusOr<std::unique_ptr<Database>> db =
      BuildDatabase(inputs, config.options, 120, config.threads,
                    config.progress ? config.progress : [](int, int) {},
                    &report);
  if (!db.ok()) return db.status();
  *whole = std::move(*db);
  result->bad = report.bad;
  std::map<std::string, int> by_name;
  for (int id = 0; id < (*whole)->num_motions(); ++id) {
    by_name[(*whole)->info(id).name] = id;
  }
  item_motion->assign(items.size(), -1);
  for (size_t i = 0; i < items.size(); ++i) {
    auto f = by_name.find(items[i].input.name);
    if (f != by_name.end()) (*item_motion)[i] = f->second;
  }
  return Status::Ok();
}

std::vector<Fold> MakeFolds(const std::string& protocol,
                            const std::vector<Item>& items,
                            const std::vector<int>& item_motion) {
  std::vector<Fold> folds;
  if (protocol == "hdm05-xsubject") {
    std::set<std::string> actors;
    for (const Item& it : items) actors.insert(it.performer);
    for (const std::string& actor : actors) {
      Fold f;
      for (size_t i = 0; i < items.size(); ++i) {
        if (item_motion[i] < 0) continue;
        (items[i].performer == actor ? f.queries : f.db).push_back(i);
      }
      folds.push_back(std::move(f));
    }
    return folds;
  }
  // One query per content x style: the first take in name order.
  std::map<std::pair<std::string, std::string>, int> first;
  for (size_t i = 0; i < items.size(); ++i) {
    if (item_motion[i] < 0) continue;
    auto key = std::make_pair(items[i].input.label, items[i].performer);
    if (!first.count(key)) first[key] = static_cast<int>(i);
  }
  Fold f;
  for (size_t i = 0; i < items.size(); ++i) {
    if (item_motion[i] >= 0) f.db.push_back(i);
  }
  for (const auto& kv : first) f.queries.push_back(kv.second);
  folds.push_back(std::move(f));
  return folds;
}

// The searches of one protocol: per fold, its databases (one per query style
// with exclude_same_style), every query by every method.
class Searcher {
 public:
  Searcher(const EvalConfig& config, const std::vector<Item>& items,
           const Database& whole, const std::vector<int>& item_motion)
      : config_(config),
        items_(items),
        whole_(whole),
        item_motion_(item_motion) {}

  void RunFold(const Fold& fold, Outcomes* out) {
    dbs_.clear();
    int done = 0;
    for (int qi : fold.queries) {
      if (config_.limit > 0 && done >= config_.limit) break;
      ++done;
      const Database& db = DatabaseFor(fold, items_[qi].performer);
      out->exhaustive.push_back(
          RunQuery(db, qi, SearchMethod::kExhaustive));
      out->two_level.push_back(RunQuery(db, qi, SearchMethod::kTwoLevel));
    }
  }

 private:
  const Database& DatabaseFor(const Fold& fold, const std::string& style) {
    const std::string key = config_.exclude_same_style ? style : "";
    auto it = dbs_.find(key);
    if (it != dbs_.end()) return *it->second;
    auto db = std::make_unique<Database>(config_.options);
    for (int i : fold.db) {
      if (config_.exclude_same_style && items_[i].performer == style) continue;
      const int id = item_motion_[i];
      db->Add(whole_.info(id), whole_.motion(id));
    }
    Status s = db->BuildIndex();
    if (!s.ok()) std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return *dbs_.emplace(key, std::move(db)).first->second;
  }

  Ranked RunQuery(const Database& db, int qi, SearchMethod method) const {
    const std::string& name = items_[qi].input.name;
    const std::string& label = items_[qi].input.label;
    Ranked r;
    for (int id = 0; id < db.num_motions(); ++id) {
      if (db.info(id).name == name) continue;
      if (db.info(id).label == label) ++r.total_relevant;
    }
    SearchOptions so = config_.search;
    so.method = method;
    so.exclude_name = name;
    SearchStats st;
    const double t0 = NowSeconds();
    const std::vector<Hit> hits =
        db.Search(whole_.motion(item_motion_[qi]), so, &st);
    r.ms = (NowSeconds() - t0) * 1e3;
    r.cells = st.cells;
    for (const Hit& h : hits) {
      r.relevant.push_back(db.info(h.motion).label == label);
      if (r.top10.size() < 10) r.top10.push_back(h.motion);
    }
    return r;
  }

  const EvalConfig& config_;
  const std::vector<Item>& items_;
  const Database& whole_;
  const std::vector<int>& item_motion_;
  std::map<std::string, std::unique_ptr<Database>> dbs_;
};

// Share of `reference`'s ids that `got` holds too.
double Recall(const std::vector<int>& reference, const std::vector<int>& got) {
  if (reference.empty()) return 0;
  int common = 0;
  for (int id : reference) {
    common += std::count(got.begin(), got.end(), id) > 0;
  }
  return static_cast<double>(common) / reference.size();
}

// The metrics of one method's outcomes; with `against`, recall@10 of its
// top 10 against theirs (query by query).
EvalMetrics Summarise(const std::vector<Ranked>& ranked, int top,
                      const std::vector<Ranked>* against) {
  EvalMetrics m;
  m.queries = static_cast<int>(ranked.size());
  double cells = 0, recall = 0;
  std::vector<double> ms;
  for (size_t q = 0; q < ranked.size(); ++q) {
    const Ranked& r = ranked[q];
    m.p1 += PrecisionAt(r.relevant, 1);
    m.p5 += PrecisionAt(r.relevant, 5);
    m.map += AveragePrecision(r.relevant, r.total_relevant, top);
    cells += static_cast<double>(r.cells);
    ms.push_back(r.ms);
    if (against) recall += Recall((*against)[q].top10, r.top10);
  }
  const int n = std::max(1, m.queries);
  m.p1 /= n;
  m.p5 /= n;
  m.map /= n;
  m.cells_per_query = cells / n;
  if (against) m.recall10 = recall / n;
  std::sort(ms.begin(), ms.end());
  m.median_ms = ms.empty() ? 0 : ms[ms.size() / 2];
  return m;
}

}  // namespace

SearchOptions EvalSearchDefaults() {
  SearchOptions o;
  o.top_k = 50;
  return o;
}

void PrintAnalysisProgress(int done, int total) {
  if (done == total || done % 100 == 0) {
    std::fprintf(stderr, "\ranalysed %d/%d", done, total);
  }
  if (done == total) std::fprintf(stderr, "\n");
}

nlohmann::ordered_json EvalMethodJson(const EvalResult& result,
                                      const EvalMethod& method,
                                      FeatureSet feature_set) {
  // Rounded as the table prints them (4 decimals; recall 6, ms 3).
  auto round = [](double v, double scale) {
    return std::round(v * scale) / scale;
  };
  const EvalMetrics& t = method.overall;
  nlohmann::ordered_json j;
  j["protocol"] = result.protocol;
  j["method"] = method.name;
  j["feature_set"] = FeatureSetName(feature_set);
  j["queries"] = t.queries;
  j["p1"] = round(t.p1, 1e4);
  j["p5"] = round(t.p5, 1e4);
  j["map"] = round(t.map, 1e4);
  if (std::isnan(t.recall10)) {
    j["recall10"] = nullptr;
  } else {
    j["recall10"] = round(t.recall10, 1e6);
  }
  j["cells_per_query"] = std::llround(t.cells_per_query);
  j["median_ms"] = round(t.median_ms, 1e3);
  return j;
}

const std::vector<std::string>& EvalProtocols() {
  static const std::vector<std::string> kProtocols = {"hdm05-xsubject",
                                                      "bandai2-content"};
  return kProtocols;
}

bool IsEvalProtocol(const std::string& name) {
  const std::vector<std::string>& p = EvalProtocols();
  return std::find(p.begin(), p.end(), name) != p.end();
}

double AveragePrecision(const std::vector<bool>& relevant, int total_relevant,
                        int top) {
  const int denom = std::min(total_relevant, top);
  if (denom <= 0) return 0;
  double sum = 0;
  int hits = 0;
  for (int k = 0; k < static_cast<int>(relevant.size()) && k < top; ++k) {
    if (relevant[k]) {
      ++hits;
      sum += static_cast<double>(hits) / (k + 1);
    }
  }
  return sum / denom;
}

double PrecisionAt(const std::vector<bool>& relevant, int k) {
  if (k <= 0) return 0;
  int r = 0;
  for (int i = 0; i < k && i < static_cast<int>(relevant.size()); ++i) {
    r += relevant[i];
  }
  return static_cast<double>(r) / k;
}

Status Evaluate(const EvalConfig& config, EvalResult* result) {
  if (!IsEvalProtocol(config.protocol)) {
    return Status::InvalidArgument("unknown protocol " + config.protocol);
  }
  *result = EvalResult();
  result->protocol = config.protocol;
  std::vector<Item> items;
  if (Status s = CollectItems(config, &items); !s.ok()) return s;
  result->files = static_cast<int>(items.size());
  std::unique_ptr<Database> whole;
  std::vector<int> item_motion;
  if (Status s = AnalyseItems(config, items, &whole, &item_motion, result);
      !s.ok()) {
    return s;
  }
  Outcomes out;
  Searcher searcher(config, items, *whole, item_motion);
  for (const Fold& fold : MakeFolds(config.protocol, items, item_motion)) {
    searcher.RunFold(fold, &out);
  }
  const int top = config.search.top_k;
  result->methods.push_back(
      {"exhaustive", Summarise(out.exhaustive, top, nullptr)});
  result->methods.push_back(
      {"two-level", Summarise(out.two_level, top, &out.exhaustive)});
  return Status::Ok();
}

}  // namespace kinematch::tools
