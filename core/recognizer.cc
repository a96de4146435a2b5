// core/recognizer.cc
#include "core/recognizer.h"

#include <algorithm>
#include <cmath>

#include "core/database.h"

namespace kinematch {

bool RecognizerOptions::IsValid(std::string* error) const {
  if (!(min_confidence >= 0 && min_confidence <= 1)) {
    if (error) *error = "recognition confidence must be in [0, 1]";
    return false;
  }
  if (agree_hits < 1 || agree_hits > 1000) {
    if (error) *error = "recognition agree hits must be in [1, 1000]";
    return false;
  }
  if (!(min_spread >= 0)) {
    if (error) *error = "recognition spread must be >= 0";
    return false;
  }
  if (!(max_spread >= min_spread)) {
    if (error) *error = "recognition max spread must be >= its min spread";
    return false;
  }
  if (!(confirm_seconds >= 0 && std::isfinite(confirm_seconds)) ||
      !(source_fps >= 0 && std::isfinite(source_fps))) {
    if (error) {
      *error = "recognition confirm seconds and source fps must be >= 0";
    }
    return false;
  }
  if (confirm < 1 || confirm > 1000 || release < 1 || release > 1000) {
    if (error) *error = "recognition confirm and release must be in [1, 1000]";
    return false;
  }
  return true;
}

Recognizer::Recognizer(const RecognizerOptions& options) : options_(options) {}

void Recognizer::End(std::vector<Recognition>* out) {
  if (current_.label.empty()) return;
  current_.started = false;
  out->push_back(current_);
  current_.label.clear();
  misses_ = 0;
}

void Recognizer::Observe(std::string_view label, std::string_view motion,
                         float confidence, Agreement agreement, float spread,
                         uint64_t seq, uint64_t window_first_seq,
                         std::vector<Recognition>* out) {
  const bool agrees =
      agreement.leading >= std::min(options_.agree_hits, agreement.could);
  const bool votes = !label.empty() && confidence >= options_.min_confidence &&
                     agrees && spread >= options_.min_spread &&
                     spread <= options_.max_spread;
  // After this answer, the latest vote is its own.
  struct RecordVote {
    Recognizer* r;
    bool votes;
    std::string_view label;
    uint64_t seq, window_first_seq;
    ~RecordVote() {
      if (votes) {
        if (label != r->last_vote_label_) {
          r->last_run_first_ = r->RunStart(label, window_first_seq);
          r->last_vote_label_.assign(label.data(), label.size());
        }
        r->last_vote_seq_ = seq;
      }
      r->last_window_first_ = window_first_seq;
      r->answered_ = true;
    }
  } record{this, votes, label, seq, window_first_seq};
  if (!current_.label.empty()) {
    if (votes && label == current_.label) {
      misses_ = 0;
      current_.last_seq = seq;
      current_.motion.assign(motion.data(), motion.size());
      current_.confidence = std::max(current_.confidence, confidence);
      votes_ = 0;  // no other candidate survives a vote for the current
      candidate_.label.clear();
      return;
    }
    if (++misses_ >= options_.release) End(out);
  }
  if (!votes) {
    votes_ = 0;
    candidate_.label.clear();
    return;
  }
  if (label != candidate_.label) {
    candidate_.label.assign(label.data(), label.size());
    // The motion began in this window, but not before another label was
    // last named.
    candidate_.first_seq = RunStart(label, window_first_seq);
    candidate_.confidence = confidence;
    votes_ = 0;
  }
  if (++votes_ == 1) first_vote_seq_ = seq;
  candidate_.motion.assign(motion.data(), motion.size());
  candidate_.confidence = std::max(candidate_.confidence, confidence);
  candidate_.last_seq = seq;
  const bool spans = options_.source_fps <= 0 ||
                     static_cast<double>(seq - first_vote_seq_) >=
                         options_.confirm_seconds * options_.source_fps;
  if (votes_ >= options_.confirm && spans) {
    End(out);  // a different label was current: it ends first
    current_ = candidate_;
    current_.started = true;
    out->push_back(current_);
    misses_ = 0;
    votes_ = 0;
    candidate_.label.clear();
  }
}

uint64_t Recognizer::RunStart(std::string_view label,
                              uint64_t window_first_seq) const {
  if (last_vote_label_.empty() || label == last_vote_label_) {
    return window_first_seq;
  }
  // A window that starts anew (a motion boundary the matcher moved to, or
  // a sliding window) after the previous run began says where the motion
  // began. One that reaches back over that whole run, or starts where the
  // previous answer's did (the same anchored window, its answer flipped),
  // holds the previous motion too: the new one began after that label was
  // last named.
  const bool anew = !answered_ || window_first_seq != last_window_first_;
  if (anew && window_first_seq > last_run_first_) return window_first_seq;
  return std::max(window_first_seq, last_vote_seq_);
}

void Recognizer::Finish(std::vector<Recognition>* out) { End(out); }

std::unordered_map<std::string, int> LabelCounts(const Database& db) {
  std::unordered_map<std::string, int> counts;
  for (int i = 0; i < db.num_motions(); ++i) {
    const std::string& label = db.info(i).label;
    if (!label.empty()) ++counts[label];
  }
  return counts;
}

}  // namespace kinematch
