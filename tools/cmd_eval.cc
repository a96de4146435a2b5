// kinematch eval: retrieval quality of two-level matching and of the
// exhaustive baseline on a labelled protocol of the real data.
//
// Protocols:
//   hdm05-xsubject   HDM05 train (actors bd, bk, dg): for each actor, the
//                    database is the other two actors' clips and the queries
//                    are that actor's clips (3 folds, every clip a query once).
//   bandai2-content  Bandai-Namco dataset 2, labelled by content: one query
//                    per content x style (the lowest take id), the database
//                    every other dataset-2 file; --exclude-same-style also
//                    drops the query's style (= performer) from the database.
//
// Metrics over the ranked list of database motions (one hit per motion):
// P@1, P@5 (share of the first 5 with the query's label), mAP (average
// precision over the first --top hits, divided by min(relevant, --top)),
// recall@10 of two-level against exhaustive (share of the exhaustive top 10
// that two-level also returns in its top 10), distance cells per query and the
// median milliseconds per query (analysis excluded; it is the same for both).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <thread>

#include "tools/commands.h"
#include "tools/common.h"
#include "tools/flags.h"
#include "tools/search_flags.h"

namespace kinematch::tools {

namespace {

struct Item {
  InputFile input;
  std::string performer;
  std::optional<AnalyzedMotion> motion;
  MotionInfo info;
};

struct Fold {
  std::vector<int> db;       // item indices
  std::vector<int> queries;  // item indices
};

struct MethodTotals {
  double p1 = 0, p5 = 0, ap = 0, recall10 = 0;
  double cells = 0;
  std::vector<double> ms;
  int queries = 0;
};

double AveragePrecision(const std::vector<bool>& relevant, int total_relevant,
                        int top) {
  const int denom = std::min(total_relevant, top);
  if (denom == 0) return 0;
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

}  // namespace

int RunEval(const std::vector<std::string>& args) {
  Flags flags(
      "kinematch eval --protocol hdm05-xsubject|bandai2-content [options]",
      "Measures P@1, P@5, mAP, recall@10 and work (distance cells) of "
      "two-level retrieval\nand of the exhaustive DTW baseline on real, "
      "labelled data (see the source for the\nexact protocols). "
      "bandai2-content needs the unpacked data "
      "(../shared/data/unpack_all.sh).");
  std::string protocol = "hdm05-xsubject", root = DefaultDataRoot();
  SearchOptions defaults;
  defaults.top_k = 50;  // the ranked list mAP reads
  SearchFlags search(defaults);
  int limit = 0;
  int threads =
      static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool exclude_style = false, json = false;
  AnalysisFlags analysis;
  search.Register(&flags, /*tuning=*/true);
  flags.AddString("protocol", &protocol, "hdm05-xsubject or bandai2-content");
  flags.AddString("root", &root, "data folder");
  flags.AddInt("limit", &limit, "at most this many queries per fold (0 = all)");
  flags.AddInt("threads", &threads, "analysis threads");
  flags.AddBool("exclude-same-style", &exclude_style,
                "bandai2: drop the query's style from the database");
  flags.AddBool("json", &json, "one JSON object per method");
  analysis.Register(&flags);
  if (int rc = flags.Parse(args); rc >= 0) return rc;
  DatabaseOptions options;
  if (std::string e = analysis.ToOptions(&options); !e.empty()) {
    return flags.UsageError(e);
  }
  namespace fs = std::filesystem;

  // Items of the protocol, from labels.csv.
  std::vector<InputFile> all;
  if (Status s = CollectInputs({root + "/labels.csv"}, root, &all); !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
    return kExitBadInput;
  }
  std::vector<Item> items;
  for (const InputFile& in : all) {
    const bool hdm = in.name.rfind("hdm05/train/", 0) == 0;
    const bool b2 = in.name.find("/dataset-2_") != std::string::npos;
    if ((protocol == "hdm05-xsubject" && hdm) ||
        (protocol == "bandai2-content" && b2)) {
      Item it;
      it.input = in;
      it.input.label = GuessLabel(in.name);
      it.performer = GuessPerformer(in.name);
      items.push_back(std::move(it));
    }
  }
  if (protocol != "hdm05-xsubject" && protocol != "bandai2-content") {
    return flags.UsageError("unknown --protocol " + protocol);
  }
  if (items.empty()) {
    std::fprintf(stderr, "error: no files of %s under %s\n", protocol.c_str(),
                 root.c_str());
    return kExitBadInput;
  }
  if (!fs::exists(items[0].input.path)) {
    std::fprintf(stderr,
                 "error: %s is missing: unpack the archives first "
                 "(%s/unpack_all.sh TARGET, then --root TARGET)\n",
                 items[0].input.path.c_str(), root.c_str());
    return kExitBadInput;
  }

  // Analyse every file once (analysis does not depend on the database).
  std::vector<InputFile> inputs;
  for (const Item& it : items) inputs.push_back(it.input);
  BuildReport report;
  StatusOr<std::unique_ptr<Database>> whole = BuildDatabase(
      inputs, options, 120, threads,
      [](int d, int n) {
        if (d == n || d % 100 == 0)
          std::fprintf(stderr, "\ranalysed %d/%d", d, n);
        if (d == n) std::fprintf(stderr, "\n");
      },
      &report);
  if (!whole.ok()) {
    std::fprintf(stderr, "error: %s\n", whole.status().ToString().c_str());
    return kExitBadInput;
  }
  for (const auto& [name, error] : report.bad) {
    std::fprintf(stderr, "bad file: %s\n", error.c_str());
  }
  std::map<std::string, int> by_name;
  for (int id = 0; id < (*whole)->num_motions(); ++id) {
    by_name[(*whole)->info(id).name] = id;
  }
  std::vector<int> item_motion(items.size(), -1);
  for (size_t i = 0; i < items.size(); ++i) {
    auto f = by_name.find(items[i].input.name);
    if (f != by_name.end()) item_motion[i] = f->second;
  }

  // Folds.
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
  } else {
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
  }

  MethodTotals two, exh;
  SearchOptions base;
  if (std::string e = search.ToOptions(&base); !e.empty()) {
    return flags.UsageError(e);
  }
  const int top = base.top_k;
  int64_t db_frames_total = 0;
  for (const Fold& fold : folds) {
    // With --exclude-same-style the database differs per query style.
    std::map<std::string, std::unique_ptr<Database>> dbs;
    auto db_for = [&](const std::string& style) -> Database& {
      const std::string key = exclude_style ? style : "";
      auto it = dbs.find(key);
      if (it != dbs.end()) return *it->second;
      auto db = std::make_unique<Database>(options);
      for (int i : fold.db) {
        if (exclude_style && items[i].performer == style) continue;
        const int id = item_motion[i];
        db->Add((*whole)->info(id), (*whole)->motion(id));
      }
      Status s = db->BuildIndex();
      if (!s.ok()) std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
      db_frames_total += db->total_frames();
      return *dbs.emplace(key, std::move(db)).first->second;
    };
    int done = 0;
    for (int qi : fold.queries) {
      if (limit > 0 && done >= limit) break;
      ++done;
      const MotionView q = (*whole)->motion(item_motion[qi]);
      Database& db = db_for(items[qi].performer);
      const std::string& label = items[qi].input.label;
      int relevant = 0;
      for (int id = 0; id < db.num_motions(); ++id) {
        if (db.info(id).name == items[qi].input.name) continue;
        if (db.info(id).label == label) ++relevant;
      }
      std::vector<int> exh_top10;
      for (int m = 0; m < 2; ++m) {
        SearchOptions so = base;
        so.method =
            m == 0 ? SearchMethod::kExhaustive : SearchMethod::kTwoLevel;
        so.exclude_name = items[qi].input.name;
        SearchStats st;
        const double t0 = NowSeconds();
        const std::vector<Hit> hits = db.Search(q, so, &st);
        const double ms = (NowSeconds() - t0) * 1e3;
        MethodTotals& t = m == 0 ? exh : two;
        std::vector<bool> rel;
        for (const Hit& h : hits)
          rel.push_back(db.info(h.motion).label == label);
        t.p1 += !rel.empty() && rel[0];
        int r5 = 0;
        for (int k = 0; k < 5 && k < static_cast<int>(rel.size()); ++k)
          r5 += rel[k];
        t.p5 += r5 / 5.0;
        t.ap += AveragePrecision(rel, relevant, top);
        t.cells += static_cast<double>(st.cells);
        t.ms.push_back(ms);
        ++t.queries;
        std::vector<int> top10;
        for (size_t k = 0; k < hits.size() && k < 10; ++k)
          top10.push_back(hits[k].motion);
        if (m == 0) {
          exh_top10 = top10;
        } else if (!exh_top10.empty()) {
          int common = 0;
          for (int id : exh_top10) {
            common += std::count(top10.begin(), top10.end(), id) > 0;
          }
          t.recall10 += static_cast<double>(common) / exh_top10.size();
        }
      }
    }
  }
  auto print = [&](const char* name, MethodTotals& t, bool with_recall) {
    const int n = std::max(1, t.queries);
    std::sort(t.ms.begin(), t.ms.end());
    const double med = t.ms.empty() ? 0 : t.ms[t.ms.size() / 2];
    if (json) {
      std::printf(
          "{\"protocol\":%s,\"method\":%s,\"feature_set\":%s,"
          "\"queries\":%d,\"p1\":%.4f,\"p5\":%.4f,\"map\":%.4f,"
          "\"recall10\":%s,\"cells_per_query\":%.0f,\"median_ms\":%.3f}\n",
          JsonString(protocol).c_str(), JsonString(name).c_str(),
          JsonString(FeatureSetName(options.normalize.feature_set)).c_str(),
          t.queries, t.p1 / n, t.p5 / n, t.ap / n,
          with_recall ? std::to_string(t.recall10 / n).c_str() : "null",
          t.cells / n, med);
    } else {
      std::printf(
          "%-11s queries %4d  P@1 %.3f  P@5 %.3f  mAP %.3f  "
          "recall@10 %s  cells/query %12.0f  median %.2f ms\n",
          name, t.queries, t.p1 / n, t.p5 / n, t.ap / n,
          with_recall ? std::to_string(t.recall10 / n).substr(0, 5).c_str()
                      : "  -  ",
          t.cells / n, med);
    }
  };
  if (!json) {
    std::printf(
        "protocol %s%s, %zu files (%zu bad), feature set %s, tau %g, "
        "%g Hz, max leaves %d\n",
        protocol.c_str(), exclude_style ? " (same style excluded)" : "",
        items.size(), report.bad.size(),
        FeatureSetName(options.normalize.feature_set), options.ki.tau,
        options.normalize.fps, base.max_leaves);
  }
  print("exhaustive", exh, false);
  print("two-level", two, true);
  if (!json && two.cells > 0) {
    std::printf("exhaustive / two-level cells: %.1fx\n", exh.cells / two.cells);
  }
  return kExitOk;
}

}  // namespace kinematch::tools
