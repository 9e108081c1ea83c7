#include "server/store/downsample.h"

#include <cstddef>
#include <utility>

namespace needlerl::server {

void Extremes::Merge(const Extremes& o) {
  if (o.empty) return;
  if (empty) {
    *this = o;
    return;
  }
  if (o.min_value < min_value || (o.min_value == min_value && o.min_step < min_step)) {
    min_value = o.min_value;
    min_step = o.min_step;
  }
  if (o.max_value > max_value || (o.max_value == max_value && o.max_step < max_step)) {
    max_value = o.max_value;
    max_step = o.max_step;
  }
}

void AppendExtremes(const Extremes& e, std::vector<std::pair<int64_t, double>>* out) {
  if (e.empty) return;
  // Both extremes, in step order; one point when they coincide.
  if (e.min_step == e.max_step) {
    out->emplace_back(e.min_step, e.min_value);
  } else if (e.min_step < e.max_step) {
    out->emplace_back(e.min_step, e.min_value);
    out->emplace_back(e.max_step, e.max_value);
  } else {
    out->emplace_back(e.max_step, e.max_value);
    out->emplace_back(e.min_step, e.min_value);
  }
}

Downsampler::Downsampler(int64_t count, int64_t min_step, int64_t max_step, int max_points)
    : min_step_(min_step),
      max_step_(max_step),
      span_(static_cast<double>(max_step - min_step) + 1.0),
      buckets_(count > max_points ? max_points / 2 : 0) {
  if (count > max_points && buckets_ == 0) buckets_ = 1;
  out_.reserve(static_cast<size_t>(buckets_ ? 2 * buckets_ : count));
}

int64_t Downsampler::BucketOf(int64_t step) const {
  auto index = static_cast<int64_t>(static_cast<double>(step - min_step_) / span_ *
                                    static_cast<double>(buckets_));
  return index >= buckets_ ? buckets_ - 1 : index;
}

std::vector<int64_t> Downsampler::BucketStarts() const {
  std::vector<int64_t> starts;
  if (buckets_ == 0) return starts;
  // BucketOf never decreases with the step: each start is the first step of a higher bucket,
  // found by bisection over (previous start, max_step]. Buckets no step falls into are skipped.
  int64_t start = min_step_;
  while (true) {
    starts.push_back(start);
    const int64_t bucket = BucketOf(start);
    if (bucket == buckets_ - 1 || BucketOf(max_step_) == bucket) break;
    int64_t lo = start, hi = max_step_;  // BucketOf(lo) == bucket < BucketOf(hi)
    while (hi - lo > 1) {
      const int64_t mid = lo + (hi - lo) / 2;
      (BucketOf(mid) == bucket ? lo : hi) = mid;
    }
    start = hi;
  }
  return starts;
}

void Downsampler::Add(int64_t step, double value) {
  if (buckets_ == 0) {
    out_.emplace_back(step, value);
    return;
  }
  const int64_t index = BucketOf(step);
  if (index != current_) {
    if (current_ >= 0) AppendExtremes(bucket_, &out_);
    current_ = index;
    bucket_ = Extremes{};
  }
  // The first point of a bucket is both extremes until a strictly lower or higher one comes.
  bucket_.Merge(step, value);
}

std::vector<std::pair<int64_t, double>> Downsampler::Finish() {
  if (buckets_ > 0 && current_ >= 0) AppendExtremes(bucket_, &out_);
  current_ = -1;
  return std::move(out_);
}

}  // namespace needlerl::server
