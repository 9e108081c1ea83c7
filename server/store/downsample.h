// Downsampling of a metric series for plotting: the step range is cut into buckets and each
// bucket keeps its minimum and its maximum point, so spikes and dips survive (unlike averaging
// or striding) and the result never exceeds max_points.
//
// Thread safety: a Downsampler is used by one thread.
#ifndef NEEDLERL_SERVER_DOWNSAMPLE_H_
#define NEEDLERL_SERVER_DOWNSAMPLE_H_

#include <cstdint>
#include <utility>
#include <vector>

namespace needlerl::server {

// The extremes of a set of points: the minimum and the maximum point, each the earliest among
// equal values (what a Downsampler keeps of one bucket). `empty` until a point is merged.
struct Extremes {
  bool empty = true;
  int64_t min_step = 0, max_step = 0;
  double min_value = 0, max_value = 0;
  // Merges the extremes of points disjoint from these.
  void Merge(const Extremes& other);
  void Merge(int64_t step, double value) { Merge(Extremes{false, step, step, value, value}); }
};

// Appends the extremes' points in step order: one point when they are the same point.
void AppendExtremes(const Extremes& e, std::vector<std::pair<int64_t, double>>* out);

class Downsampler {
 public:
  // `count` points with steps in [min_step, max_step] will be added in step order.
  Downsampler(int64_t count, int64_t min_step, int64_t max_step, int max_points);
  void Add(int64_t step, double value);
  // The kept points in step order; at most max_points of them.
  std::vector<std::pair<int64_t, double>> Finish();
  bool downsampled() const { return buckets_ > 0; }
  // The buckets' first steps, in order: bucket i holds the steps in [starts[i], starts[i + 1])
  // (the last one up to max_step). Empty when every point is kept.
  std::vector<int64_t> BucketStarts() const;

 private:
  int64_t BucketOf(int64_t step) const;

  int64_t min_step_, max_step_;
  double span_;
  int64_t buckets_;  // 0: keep every point
  int64_t current_ = -1;
  Extremes bucket_;
  std::vector<std::pair<int64_t, double>> out_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_DOWNSAMPLE_H_
