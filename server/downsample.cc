#include "server/downsample.h"

#include <cstddef>
#include <utility>

namespace needlerl::server {

Downsampler::Downsampler(int64_t count, int64_t min_step, int64_t max_step, int max_points)
    : min_step_(min_step),
      span_(static_cast<double>(max_step - min_step) + 1.0),
      buckets_(count > max_points ? max_points / 2 : 0) {
  if (count > max_points && buckets_ == 0) buckets_ = 1;
  out_.reserve(static_cast<size_t>(buckets_ ? 2 * buckets_ : count));
}

void Downsampler::Emit(const Bucket& b) {
  // Both extremes, in step order; one point when they coincide.
  if (b.min_step == b.max_step) {
    out_.emplace_back(b.min_step, b.min_value);
  } else if (b.min_step < b.max_step) {
    out_.emplace_back(b.min_step, b.min_value);
    out_.emplace_back(b.max_step, b.max_value);
  } else {
    out_.emplace_back(b.max_step, b.max_value);
    out_.emplace_back(b.min_step, b.min_value);
  }
}

void Downsampler::Add(int64_t step, double value) {
  if (buckets_ == 0) {
    out_.emplace_back(step, value);
    return;
  }
  auto index = static_cast<int64_t>(static_cast<double>(step - min_step_) / span_ *
                                    static_cast<double>(buckets_));
  if (index >= buckets_) index = buckets_ - 1;
  if (index != current_) {
    if (current_ >= 0) Emit(bucket_);
    current_ = index;
    bucket_ = {step, step, value, value};
    return;
  }
  if (value < bucket_.min_value) {
    bucket_.min_value = value;
    bucket_.min_step = step;
  }
  if (value > bucket_.max_value) {
    bucket_.max_value = value;
    bucket_.max_step = step;
  }
}

std::vector<std::pair<int64_t, double>> Downsampler::Finish() {
  if (buckets_ > 0 && current_ >= 0) Emit(bucket_);
  current_ = -1;
  return std::move(out_);
}

}  // namespace needlerl::server
