// tools/eval/eval.cc: Evaluate in steps: the protocol's items, one analysis of
// every file, the folds, the search of every query by every method, and the
// metrics over the ranked lists.
#include "tools/eval/eval.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "core/confidence.h"
#include "core/reference_dtw.h"
#include "core/variants.h"
#include "tools/cli/common.h"

namespace kinematch::tools {

namespace {

using Item = SourcedFile;

constexpr char kWholeClipName[] = "whole-clip DTW";
constexpr char kExhaustivePlainName[] = "exhaustive, no hub";

struct Fold {
  std::vector<int> db;       // item indices
  std::vector<int> queries;  // item indices
};

bool WantsSource(const std::string& protocol, const std::string& source) {
  if (protocol == "mixed") return true;
  return (protocol == "hdm05-xsubject" && source == kHdm05) ||
         (protocol == "bandai2-content" && source == kBandai2);
}

// What one method returned for one query.
struct Ranked {
  std::string source;          // the query's
  std::vector<bool> relevant;  // per hit, best first
  int total_relevant = 0;      // relevant motions in the query's database
  int64_t cells = 0;
  double ms = 0;
  std::vector<int> top10;        // motion ids of the first 10 hits
  double top_score = -HUGE_VAL;  // HitScore of the first hit (-inf: none)
  EvalQuery record;              // the query and its first hits
};

// How sure a hit is, higher = closer: its calibrated confidence
// (core/confidence.h; every database eval builds is calibrated as `kinematch
// build` calibrates an index).
double HitScore(const Hit& hit) { return hit.confidence; }

// Per method, every query's outcome, in query order.
struct Outcomes {
  std::vector<Ranked> whole_clip, exhaustive, two_level;
  // Exhaustive search without the hub correction (core/hubness.h), when it
  // is on: plain DTW, the number to beat.
  std::vector<Ranked> exhaustive_plain;
  // Two-level again, each query against its database without its class
  // (null rejection).
  std::vector<Ranked> absent;
};

// The protocol's files, from root/labels.csv, labelled by their name.
Status CollectItems(const EvalConfig& config, std::vector<Item>* items) {
  if (Status s = CollectSourcedFiles(
          config.root,
          [&](const char* source) {
            return WantsSource(config.protocol, source);
          },
          items);
      !s.ok()) {
    return s;
  }
  if (items->empty()) {
    return Status::NotFound("no files of " + config.protocol + " under " +
                            config.root);
  }
  if (!std::filesystem::exists((*items)[0].input.path)) {
    return Status::NotFound(
        (*items)[0].input.path + " is missing: unpack the archives first (" +
        config.root + "/unpack_all.sh TARGET, then --root TARGET)");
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
  StatusOr<std::unique_ptr<Database>> db = BuildDatabase(
      inputs, config.options, kDefaultAmcFps, config.threads,
      config.progress ? config.progress : [](int, int) {}, &report);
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

// hdm05-xsubject: one fold per actor, the other actors' clips the database.
// bandai2-content: one fold, the queries one per content x style (the first
// take in name order), every file the database. mixed: both, every fold's
// database holding the other source's database files too.
std::vector<Fold> MakeFolds(const std::vector<Item>& items,
                            const std::vector<int>& item_motion) {
  std::vector<int> hdm, b2;  // analysed items of each source
  for (size_t i = 0; i < items.size(); ++i) {
    if (item_motion[i] < 0) continue;
    (items[i].source == kHdm05 ? hdm : b2).push_back(static_cast<int>(i));
  }
  std::vector<Fold> folds;
  std::set<std::string> actors;
  for (int i : hdm) actors.insert(items[i].performer);
  for (const std::string& actor : actors) {
    Fold f;
    for (int i : hdm)
      (items[i].performer == actor ? f.queries : f.db).push_back(i);
    f.db.insert(f.db.end(), b2.begin(), b2.end());
    folds.push_back(std::move(f));
  }
  if (!b2.empty()) {
    std::map<std::pair<std::string, std::string>, int> first;
    for (int i : b2) {
      auto key = std::make_pair(items[i].input.label, items[i].performer);
      if (!first.count(key)) first[key] = i;
    }
    Fold f;
    f.db = hdm;
    f.db.insert(f.db.end(), b2.begin(), b2.end());
    std::sort(f.db.begin(), f.db.end());
    for (const auto& kv : first) f.queries.push_back(kv.second);
    folds.push_back(std::move(f));
  }
  return folds;
}

// A fold's database and the item each of its motions is.
struct FoldDb {
  std::unique_ptr<Database> db;
  std::vector<int> item;  // per motion id
};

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

  // The reference's features of every analysed item: the leading 15 floats
  // of the analysed frames where those are ReferencePose's (F15, F30 and F39
  // start with the F15 joints; 30 Hz), else computed from the file again.
  Status PrepareReference() {
    const NormalizeOptions& n = config_.options.normalize;
    const bool shared =
        n.fps == kReferenceFps && (n.feature_set == FeatureSet::kF15 ||
                                   n.feature_set == FeatureSet::kF30 ||
                                   n.feature_set == FeatureSet::kF39);
    reference_.assign(items_.size(), SeqView{});
    if (!shared) reference_storage_.resize(items_.size());
    for (size_t i = 0; i < items_.size(); ++i) {
      if (item_motion_[i] < 0) continue;
      if (shared) {
        const MotionView m = whole_.motion(item_motion_[i]);
        reference_[i] = SeqView{m.features.data(), m.num_frames, m.dims};
        continue;
      }
      StatusOr<LoadedBody> b = LoadBody(items_[i].input.path, kDefaultAmcFps);
      if (!b.ok()) return b.status();
      reference_storage_[i] = ReferencePose(b->body);
      reference_[i] = SeqView{
          reference_storage_[i].data(),
          static_cast<int>(reference_storage_[i].size()) / kReferenceDims,
          kReferenceDims};
    }
    return Status::Ok();
  }

  void RunFold(const Fold& fold, Outcomes* out) {
    dbs_.clear();
    absent_ = FoldDb();
    absent_key_.clear();
    int done = 0;
    for (int qi : fold.queries) {
      if (config_.limit > 0 && done >= config_.limit) break;
      ++done;
      const FoldDb& db = DatabaseFor(fold, qi);
      out->whole_clip.push_back(RunWholeClip(db, qi));
      out->exhaustive.push_back(RunQuery(db, qi, SearchMethod::kExhaustive));
      if (config_.search.hub_weight > 0) {
        out->exhaustive_plain.push_back(
            RunQuery(db, qi, SearchMethod::kExhaustive, /*hub_weight=*/0));
      }
      out->two_level.push_back(RunQuery(db, qi, SearchMethod::kTwoLevel));
      out->absent.push_back(RunQuery(DatabaseWithoutClass(fold, qi), qi,
                                     SearchMethod::kTwoLevel));
    }
  }

 private:
  // The fold's database for query qi: every database item of the fold, less
  // the query's style (of its own source) with exclude_same_style.
  const FoldDb& DatabaseFor(const Fold& fold, int qi) {
    const Item& q = items_[qi];
    const std::string key =
        config_.exclude_same_style ? q.source + "/" + q.performer : "";
    auto it = dbs_.find(key);
    if (it != dbs_.end()) return it->second;
    FoldDb fdb;
    fdb.db = std::make_unique<Database>(config_.options);
    for (int i : fold.db) {
      if (config_.exclude_same_style && items_[i].source == q.source &&
          items_[i].performer == q.performer) {
        continue;
      }
      const int id = item_motion_[i];
      fdb.db->Add(whole_.info(id), whole_.motion(id));
      fdb.item.push_back(i);
    }
    BuildAndCalibrate(fdb.db.get());
    return dbs_.emplace(key, std::move(fdb)).first->second;
  }

  // The index tree and the confidence calibration, from the fixed seed of
  // `kinematch build`, searched with eval's options.
  void BuildAndCalibrate(Database* db) const {
    if (Status s = db->BuildIndex(); !s.ok()) {
      std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
      return;
    }
    // The radii first: the calibration's null scores are hub-corrected.
    if (config_.search.hub_weight > 0) {
      Status s = AddNeighbourRadii(db, config_.search, config_.threads);
      if (!s.ok()) {
        std::fprintf(stderr, "warning: no hub correction: %s\n",
                     s.ToString().c_str());
      }
    }
    CalibrationOptions co;
    co.threads = config_.threads;
    co.search = config_.search;
    co.search.top_k = 1;
    StatusOr<ConfidenceCalibration> cal = CalibrateConfidence(*db, co);
    if (!cal.ok()) {
      std::fprintf(stderr, "warning: no confidence calibration: %s\n",
                   cal.status().ToString().c_str());
      return;
    }
    db->SetCalibration(
        std::make_shared<const ConfidenceCalibration>(std::move(*cal)));
  }

  // DatabaseFor(fold, qi) less every motion of the query's class (of its
  // source): the query's class is absent. Reuses the analysed motions; one
  // such database is kept at a time (the folds' queries come class by class).
  const FoldDb& DatabaseWithoutClass(const Fold& fold, int qi) {
    const Item& q = items_[qi];
    const std::string key = (config_.exclude_same_style ? q.performer : "") +
                            "|" + q.source + "/" + q.input.label;
    if (absent_key_ == key && absent_.db) return absent_;
    absent_ = FoldDb();
    absent_key_ = key;
    const FoldDb& full = DatabaseFor(fold, qi);
    absent_.db = std::make_unique<Database>(config_.options);
    for (int id = 0; id < full.db->num_motions(); ++id) {
      const Item& d = items_[full.item[id]];
      if (d.source == q.source && d.input.label == q.input.label) continue;
      absent_.db->Add(full.db->info(id), full.db->motion(id));
      absent_.item.push_back(full.item[id]);
    }
    BuildAndCalibrate(absent_.db.get());
    return absent_;
  }

  // Whether database motion id of fdb is relevant to query qi: same label,
  // same source.
  bool Relevant(const FoldDb& fdb, int id, int qi) const {
    const Item& d = items_[fdb.item[id]];
    return d.source == items_[qi].source &&
           d.input.label == items_[qi].input.label;
  }

  // hub_weight < 0: the configured one.
  Ranked RunQuery(const FoldDb& fdb, int qi, SearchMethod method,
                  float hub_weight = -1) const {
    const Database& db = *fdb.db;
    const std::string& name = items_[qi].input.name;
    Ranked r;
    r.source = items_[qi].source;
    for (int id = 0; id < db.num_motions(); ++id) {
      if (db.info(id).name == name) continue;
      if (Relevant(fdb, id, qi)) ++r.total_relevant;
    }
    SearchOptions so = config_.search;
    so.method = method;
    so.exclude_motions = MotionsOfFile(db, name, /*variants=*/false);
    if (hub_weight >= 0) so.hub_weight = hub_weight;
    SearchStats st;
    const double t0 = NowSeconds();
    const std::vector<Hit> hits =
        db.Search(whole_.motion(item_motion_[qi]), so, &st);
    r.ms = (NowSeconds() - t0) * 1e3;
    r.cells = st.cells;
    if (!hits.empty()) r.top_score = HitScore(hits[0]);
    StartRecord(qi, &r);
    for (const Hit& h : hits) {
      r.relevant.push_back(Relevant(fdb, h.motion, qi));
      if (r.top10.size() < 10) r.top10.push_back(h.motion);
      Record(fdb, h.motion, h.distance, h.confidence, r.relevant.back(), &r);
    }
    return r;
  }

  // The query's name, label and source in r->record.
  void StartRecord(int qi, Ranked* r) const {
    r->record.query = items_[qi].input.name;
    r->record.label = items_[qi].input.label;
    r->record.source = items_[qi].source;
  }
  // Adds a hit to r->record while it holds fewer than kEvalQueryHits.
  void Record(const FoldDb& fdb, int id, float distance, float confidence,
              bool relevant, Ranked* r) const {
    if (r->record.hits.size() >= kEvalQueryHits) return;
    const Item& d = items_[fdb.item[id]];
    r->record.hits.push_back(
        {d.input.name, d.input.label, distance, confidence, relevant});
  }

  // The whole-clip DTW reference (core/reference_dtw.h): every database
  // motion but the query's own file, ranked by WholeClipDtw of their
  // ReferencePose features, the first top_k kept.
  Ranked RunWholeClip(const FoldDb& fdb, int qi) {
    const Database& db = *fdb.db;
    const std::string& name = items_[qi].input.name;
    Ranked r;
    r.source = items_[qi].source;
    const double t0 = NowSeconds();
    const SeqView q = reference_[qi];
    std::vector<std::pair<float, int>> scored;
    for (int id = 0; id < db.num_motions(); ++id) {
      if (db.info(id).name == name) continue;
      if (Relevant(fdb, id, qi)) ++r.total_relevant;
      scored.emplace_back(
          WholeClipDtw(q, reference_[fdb.item[id]], kReferenceDims,
                       WholeClipDtwOptions(), &dtw_rows_, &r.cells),
          id);
    }
    const size_t keep =
        std::min(scored.size(), static_cast<size_t>(config_.search.top_k));
    std::partial_sort(scored.begin(), scored.begin() + keep, scored.end());
    r.ms = (NowSeconds() - t0) * 1e3;
    StartRecord(qi, &r);
    for (size_t k = 0; k < keep; ++k) {
      r.relevant.push_back(Relevant(fdb, scored[k].second, qi));
      if (r.top10.size() < 10) r.top10.push_back(scored[k].second);
      Record(fdb, scored[k].second, scored[k].first, kConfidenceUnknown,
             r.relevant.back(), &r);
    }
    return r;
  }

  const EvalConfig& config_;
  const std::vector<Item>& items_;
  const Database& whole_;
  const std::vector<int>& item_motion_;
  std::map<std::string, FoldDb> dbs_;
  std::string absent_key_;
  FoldDb absent_;
  std::vector<SeqView> reference_;  // per item: its ReferencePose frames
  std::vector<std::vector<float>> reference_storage_;  // where not in whole_
  std::vector<float> dtw_rows_;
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

// The metrics of one method's outcomes over the queries of `source` (every
// query when empty); with `against`, recall@10 of its top 10 against theirs
// (query by query).
EvalMetrics Summarise(const std::vector<Ranked>& ranked, int top,
                      const std::vector<Ranked>* against,
                      const std::string& source) {
  EvalMetrics m;
  double cells = 0, recall = 0;
  std::vector<double> ms;
  for (size_t q = 0; q < ranked.size(); ++q) {
    const Ranked& r = ranked[q];
    if (!source.empty() && r.source != source) continue;
    ++m.queries;
    m.p1 += PrecisionAt(r.relevant, 1);
    m.p5 += PrecisionAt(r.relevant, 5);
    m.map += AveragePrecision(r.relevant, r.total_relevant, top);
    m.ap10 += AveragePrecision(r.relevant, r.total_relevant, 10);
    cells += static_cast<double>(r.cells);
    ms.push_back(r.ms);
    if (against) recall += Recall((*against)[q].top10, r.top10);
  }
  const int n = std::max(1, m.queries);
  m.p1 /= n;
  m.p5 /= n;
  m.map /= n;
  m.ap10 /= n;
  m.cells_per_query = cells / n;
  if (against) m.recall10 = recall / n;
  std::sort(ms.begin(), ms.end());
  m.median_ms = ms.empty() ? 0 : ms[ms.size() / 2];
  return m;
}

// One method's metrics, overall and (with several sources) per source.
EvalMethod MakeMethod(const std::string& name,
                      const std::vector<Ranked>& ranked,
                      const std::vector<Ranked>* against, int top,
                      const std::set<std::string>& sources) {
  EvalMethod m;
  m.name = name;
  m.overall = Summarise(ranked, top, against, "");
  for (const Ranked& r : ranked) {
    if (!r.record.query.empty()) m.queries.push_back(r.record);
  }
  if (sources.size() > 1) {
    for (const std::string& source : sources) {
      m.per_source.emplace_back(source,
                                Summarise(ranked, top, against, source));
    }
  }
  return m;
}

// Null rejection over the queries of `source` (every query when empty): the
// top hit's score with the class present (the ordinary search) against
// absent (the database without it).
EvalNullRejection SummariseNull(const std::vector<Ranked>& present,
                                const std::vector<Ranked>& absent,
                                const std::string& source) {
  EvalNullRejection n;
  std::vector<double> pos, neg;
  int rejected = 0, rejected_absent = 0;
  for (size_t q = 0; q < present.size(); ++q) {
    if (!source.empty() && present[q].source != source) continue;
    pos.push_back(present[q].top_score);
    neg.push_back(absent[q].top_score);
    rejected += !(present[q].top_score >= kDefaultMinConfidence);
    rejected_absent += !(absent[q].top_score >= kDefaultMinConfidence);
  }
  n.present = static_cast<int>(pos.size());
  n.absent = static_cast<int>(neg.size());
  n.auc = RocAuc(pos, neg);
  if (n.present > 0) {
    n.rejected_present = static_cast<double>(rejected) / n.present;
  }
  if (n.absent > 0) {
    n.rejected_absent = static_cast<double>(rejected_absent) / n.absent;
  }
  return n;
}

// --- at scale ----------------------------------------------------------------

// A database entry of the scale protocol: a real file or a variant of one.
struct ScaleEntry {
  int file = 0;
  int variant = 0;  // 0 real, else 1 + its index in ScaleVariantKinds()
  int upper = -1;   // the upper-body donor's file, or -1
};

// The label a variant shows: a mirror swaps the side of a sided class
// ("left" <-> "right" in Bandai's names); a sided HDM05 class, whose
// opposite is not among the protocol's classes, gets a label of its own.
std::string VariantLabel(const std::string& source, const std::string& label,
                         bool mirror) {
  if (!mirror) return label;
  if (source == kBandai2) {
    for (const auto& [from, to] :
         {std::make_pair("left", "right"), std::make_pair("right", "left")}) {
      const size_t at = label.find(from);
      if (at != std::string::npos) {
        return label.substr(0, at) + to + label.substr(at + strlen(from));
      }
    }
    return label;
  }
  static const std::set<std::string> kSided = {"grabHighR",
                                               "depositFloorR",
                                               "kickLFront1Reps",
                                               "elbowToKnee1RepsLelbowStart",
                                               "jogLeftCircle4StepsRstart",
                                               "sneak2StepsLStart"};
  return kSided.count(label) ? label + MirrorSuffix() : label;
}

std::string SourceOf(const std::string& name) {
  if (name.rfind("hdm05/", 0) == 0) return kHdm05;
  if (name.find("/dataset-2_") != std::string::npos) return kBandai2;
  return name.substr(0, name.find('/'));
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

std::vector<nlohmann::ordered_json> EvalJsonRows(const EvalResult& result,
                                                 FeatureSet feature_set) {
  // Rounded as the table prints them (4 decimals; recall 6, ms 3).
  auto round = [](double v, double scale) {
    return std::round(v * scale) / scale;
  };
  auto row = [&](const std::string& method, const std::string& source,
                 const EvalMetrics& t) {
    nlohmann::ordered_json j;
    j["protocol"] = result.protocol;
    j["method"] = method;
    j["source"] = source;
    j["feature_set"] = EnumName(feature_set);
    j["queries"] = t.queries;
    j["p1"] = round(t.p1, 1e4);
    j["p5"] = round(t.p5, 1e4);
    j["map"] = round(t.map, 1e4);
    j["ap10"] = round(t.ap10, 1e4);
    if (std::isnan(t.recall10)) {
      j["recall10"] = nullptr;
    } else {
      j["recall10"] = round(t.recall10, 1e6);
    }
    j["cells_per_query"] = std::llround(t.cells_per_query);
    j["median_ms"] = round(t.median_ms, 1e3);
    return j;
  };
  auto null_row = [&](const std::string& source, const EvalNullRejection& n) {
    nlohmann::ordered_json j;
    j["protocol"] = result.protocol;
    j["method"] = "two-level";
    j["source"] = source;
    j["feature_set"] = EnumName(feature_set);
    j["table"] = "null_rejection";
    j["present"] = n.present;
    j["absent"] = n.absent;
    auto number = [&](double v) {
      return std::isnan(v) ? nlohmann::ordered_json(nullptr)
                           : nlohmann::ordered_json(round(v, 1e4));
    };
    j["auc"] = number(n.auc);
    j["rejected_present"] = number(n.rejected_present);
    j["rejected_absent"] = number(n.rejected_absent);
    return j;
  };
  std::vector<nlohmann::ordered_json> rows;
  for (const EvalMethod& m : result.methods) {
    rows.push_back(row(m.name, "all", m.overall));
    for (const auto& [source, t] : m.per_source) {
      rows.push_back(row(m.name, source, t));
    }
  }
  rows.push_back(null_row("all", result.null_rejection.overall));
  for (const auto& [source, n] : result.null_rejection.per_source) {
    rows.push_back(null_row(source, n));
  }
  return rows;
}

const std::vector<std::string>& EvalProtocols() {
  static const std::vector<std::string> kProtocols = {
      "hdm05-xsubject", "bandai2-content", "mixed"};
  return kProtocols;
}

bool IsEvalProtocol(const std::string& name) {
  const std::vector<std::string>& p = EvalProtocols();
  return std::find(p.begin(), p.end(), name) != p.end();
}

Status CollectSourcedFiles(const std::string& root,
                           const std::function<bool(const char*)>& wants,
                           std::vector<SourcedFile>* out) {
  std::vector<InputFile> all;
  if (Status s = CollectInputs({root + "/labels.csv"}, root, &all); !s.ok()) {
    return s;
  }
  for (const InputFile& in : all) {
    const bool hdm = in.name.rfind("hdm05/train/", 0) == 0;
    const bool b2 = in.name.find("/dataset-2_") != std::string::npos;
    if (!hdm && !b2) continue;
    const char* source = hdm ? kHdm05 : kBandai2;
    if (!wants(source)) continue;
    SourcedFile f;
    f.input = in;
    f.input.label = GuessLabel(in.name);
    f.source = source;
    f.performer = GuessPerformer(in.name);
    out->push_back(std::move(f));
  }
  return Status::Ok();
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

double RocAuc(const std::vector<double>& positive,
              const std::vector<double>& negative) {
  if (positive.empty() || negative.empty()) return NAN;
  // Mann-Whitney: the positives' rank sum among all scores (ties get their
  // mean rank), less its minimum, over the number of pairs.
  std::vector<std::pair<double, bool>> all;
  for (double v : positive) all.emplace_back(v, true);
  for (double v : negative) all.emplace_back(v, false);
  std::sort(all.begin(), all.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  double rank_sum = 0;
  for (size_t i = 0; i < all.size();) {
    size_t j = i;
    while (j < all.size() && all[j].first == all[i].first) ++j;
    const double mean_rank = 0.5 * (i + 1 + j);  // ranks i+1 .. j
    for (size_t k = i; k < j; ++k) {
      if (all[k].second) rank_sum += mean_rank;
    }
    i = j;
  }
  const double p = static_cast<double>(positive.size());
  const double n = static_cast<double>(negative.size());
  return (rank_sum - p * (p + 1) / 2) / (p * n);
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
  if (Status s = searcher.PrepareReference(); !s.ok()) return s;
  for (const Fold& fold : MakeFolds(items, item_motion)) {
    searcher.RunFold(fold, &out);
  }
  std::set<std::string> sources;
  for (const Item& it : items) sources.insert(it.source);
  result->null_rejection.overall = SummariseNull(out.two_level, out.absent, "");
  for (const Ranked& r : out.absent) {
    result->null_rejection.absent_queries.push_back(r.record);
  }
  if (sources.size() > 1) {
    for (const std::string& source : sources) {
      result->null_rejection.per_source.emplace_back(
          source, SummariseNull(out.two_level, out.absent, source));
    }
  }
  const int top = config.search.top_k;
  result->methods.push_back(
      MakeMethod(kWholeClipName, out.whole_clip, nullptr, top, sources));
  result->methods.push_back(
      MakeMethod("exhaustive", out.exhaustive, nullptr, top, sources));
  if (!out.exhaustive_plain.empty()) {
    result->methods.push_back(MakeMethod(
        kExhaustivePlainName, out.exhaustive_plain, nullptr, top, sources));
  }
  result->methods.push_back(
      MakeMethod("two-level", out.two_level, &out.exhaustive, top, sources));
  return Status::Ok();
}

namespace {

// Every real file of splits/bench.csv that loads, in the bench's fixed
// shuffled order (an unreadable one goes to result->bad).
Status LoadScaleFiles(const EvalConfig& config, EvalResult* result,
                      std::vector<InputFile>* files,
                      std::vector<BodyMotion>* bodies) {
  std::vector<InputFile> inputs;
  if (Status s = CollectInputs({config.root + "/splits/bench.csv"}, config.root,
                               &inputs);
      !s.ok()) {
    return s;
  }
  std::vector<std::optional<BodyMotion>> loaded(inputs.size());
  ParallelFor(static_cast<int>(inputs.size()), config.threads, [&](int i) {
    StatusOr<LoadedBody> b = LoadBody(inputs[i].path, kDefaultAmcFps);
    if (b.ok()) loaded[i] = std::move(b->body);
  });
  for (size_t i = 0; i < inputs.size(); ++i) {
    if (!loaded[i]) {
      result->bad.emplace_back(inputs[i].name, inputs[i].name + ": unreadable");
      continue;
    }
    files->push_back(inputs[i]);
    bodies->push_back(std::move(*loaded[i]));
  }
  std::mt19937 rng(1);  // Fisher-Yates, as tools/bench/scale.cc
  for (size_t i = files->size(); i > 1; --i) {
    const size_t j = rng() % i;
    std::swap((*files)[i - 1], (*files)[j]);
    std::swap((*bodies)[i - 1], (*bodies)[j]);
  }
  return Status::Ok();
}

// Real files, then each kind of ScaleVariantKinds() over every file (a
// splice only where the file has that donor: same source and class,
// compatible gait), until the target.
std::vector<ScaleEntry> PlanScaleEntries(const std::vector<InputFile>& files,
                                         const std::vector<BodyMotion>& bodies,
                                         int64_t target_frames) {
  std::vector<ScaleEntry> entries;
  int64_t frames = 0;
  for (int f = 0; f < static_cast<int>(bodies.size()); ++f) {
    entries.push_back({f, 0});
    frames += bodies[f].num_frames;
  }
  if (frames >= target_frames) return entries;
  std::vector<GaitStats> gaits;
  std::vector<std::string> groups;
  for (size_t f = 0; f < bodies.size(); ++f) {
    gaits.push_back(MeasureGait(bodies[f]));
    groups.push_back(SourceOf(files[f].name) + "|" + GuessLabel(files[f].name));
  }
  const std::vector<std::vector<int>> donors =
      UpperDonors(gaits, groups, std::vector<bool>(bodies.size(), true), 2);
  const std::vector<VariantKind>& kinds = ScaleVariantKinds();
  for (int v = 1; v <= static_cast<int>(kinds.size()) && frames < target_frames;
       ++v) {
    const int d = kinds[v - 1].donor;
    for (int f = 0;
         f < static_cast<int>(bodies.size()) && frames < target_frames; ++f) {
      if (d > static_cast<int>(donors[f].size())) continue;
      entries.push_back({f, v, d > 0 ? donors[f][d - 1] : -1});
      frames += VariantFrames(bodies[f].num_frames, kinds[v - 1].recipe);
    }
  }
  return entries;
}

// The analysis and the database entry of every planned entry.
void AnalyseScaleEntries(const EvalConfig& config,
                         const std::vector<ScaleEntry>& entries,
                         const std::vector<InputFile>& files,
                         const std::vector<BodyMotion>& bodies,
                         std::vector<AnalyzedMotion>* analysed,
                         std::vector<MotionInfo>* infos) {
  analysed->assign(entries.size(), AnalyzedMotion());
  infos->assign(entries.size(), MotionInfo());
  std::atomic<int> done{0};
  ParallelFor(static_cast<int>(entries.size()), config.threads, [&](int k) {
    const ScaleEntry& e = entries[k];
    const BodyMotion& b = bodies[e.file];
    const VariantRecipe recipe =
        e.variant == 0 ? VariantRecipe()
                       : ScaleVariantKinds()[e.variant - 1].recipe;
    const BodyMotion body =
        e.variant == 0
            ? b
            : MakeVariant(b, e.upper >= 0 ? &bodies[e.upper] : nullptr, recipe);
    (*analysed)[k] = AnalyzeMotion(body, config.options);
    MotionInfo& info = (*infos)[k];
    const std::string& name = files[e.file].name;
    info.name =
        e.variant == 0
            ? name
            : name + VariantSuffix(recipe,
                                   e.upper >= 0 ? files[e.upper].name : "");
    info.label = VariantLabel(SourceOf(name), GuessLabel(name), recipe.mirror);
    info.source_fps = body.fps;
    info.source_frames = body.num_frames;
    const int d = ++done;
    if (config.progress && d % 100 == 0)
      config.progress(d, static_cast<int>(entries.size()));
  });
  if (config.progress)
    config.progress(static_cast<int>(entries.size()),
                    static_cast<int>(entries.size()));
}

// The two-level ranking of each query (an item, at entry item_entry[qi]) in
// db, its own file and that file's variants excluded.
std::vector<Ranked> RankAtScale(const EvalConfig& config, const Database& db,
                                const std::vector<Item>& items,
                                const std::vector<int>& queries,
                                const std::vector<int>& item_entry,
                                const std::vector<AnalyzedMotion>& analysed) {
  std::vector<Ranked> ranked;
  SearchScratch scratch;
  for (int qi : queries) {
    const std::string& label = items[qi].input.label;
    const std::string& source = items[qi].source;
    const std::string& name = items[qi].input.name;
    auto relevant = [&](int id) {
      const std::string& n = db.info(id).name;
      return db.info(id).label == label && SourceOf(VariantBase(n)) == source;
    };
    Ranked r;
    r.source = source;
    for (int id = 0; id < db.num_motions(); ++id) {
      if (IsNameOfFile(db.info(id).name, name, /*variants=*/true)) continue;
      r.total_relevant += relevant(id);
    }
    SearchOptions so = config.search;
    so.method = SearchMethod::kTwoLevel;
    so.exclude_motions = MotionsOfFile(db, name, /*variants=*/true);
    SearchStats st;
    const double t0 = NowSeconds();
    const std::vector<Hit> hits =
        db.Search(ViewOf(analysed[item_entry[qi]]), so, &scratch, &st);
    r.ms = (NowSeconds() - t0) * 1e3;
    r.cells = st.cells;
    for (const Hit& h : hits) r.relevant.push_back(relevant(h.motion));
    ranked.push_back(std::move(r));
  }
  return ranked;
}

}  // namespace

Status EvaluateAtScale(const EvalConfig& config, int64_t target_frames,
                       EvalResult* result) {
  *result = EvalResult();
  result->protocol = config.protocol + " at scale";
  // The protocol's queries.
  std::vector<Item> items;
  if (Status s = CollectItems(config, &items); !s.ok()) return s;
  std::vector<InputFile> files;
  std::vector<BodyMotion> bodies;
  if (Status s = LoadScaleFiles(config, result, &files, &bodies); !s.ok()) {
    return s;
  }
  const std::vector<ScaleEntry> entries =
      PlanScaleEntries(files, bodies, target_frames);
  const size_t real = files.size();
  std::vector<AnalyzedMotion> analysed;
  std::vector<MotionInfo> infos;
  AnalyseScaleEntries(config, entries, files, bodies, &analysed, &infos);
  bodies.clear();
  // The queries: the protocol's, found among the real entries by name.
  std::map<std::string, int> by_name;
  for (size_t k = 0; k < real; ++k)
    by_name[infos[k].name] = static_cast<int>(k);
  std::vector<int> item_entry(items.size(), -1);
  for (size_t i = 0; i < items.size(); ++i) {
    auto f = by_name.find(items[i].input.name);
    if (f != by_name.end()) item_entry[i] = f->second;
  }
  std::vector<int> queries;
  for (const Fold& fold : MakeFolds(items, item_entry)) {
    for (size_t q = 0; q < fold.queries.size(); ++q) {
      if (config.limit > 0 && static_cast<int>(q) >= config.limit) break;
      queries.push_back(fold.queries[q]);
    }
  }
  result->files = static_cast<int>(entries.size());
  std::set<std::string> sources;
  for (int qi : queries) sources.insert(items[qi].source);
  // Real only, then real + variants: two-level, own file and its variants
  // excluded.
  for (const size_t count : {real, entries.size()}) {
    Database db(config.options);
    int64_t src = 0;
    for (size_t k = 0; k < count; ++k) {
      db.Add(infos[k], analysed[k]);
      src += infos[k].source_frames;
    }
    if (Status s = db.BuildIndex(); !s.ok()) return s;
    if (config.search.hub_weight > 0) {
      if (Status s = AddNeighbourRadii(&db, config.search, config.threads);
          !s.ok()) {
        return s;
      }
    }
    const std::vector<Ranked> ranked =
        RankAtScale(config, db, items, queries, item_entry, analysed);
    char what[96];
    std::snprintf(what, sizeof(what), "two-level %lld frames %d motions",
                  static_cast<long long>(src), db.num_motions());
    result->methods.push_back(
        MakeMethod(what, ranked, nullptr, config.search.top_k, sources));
  }
  return Status::Ok();
}

}  // namespace kinematch::tools
