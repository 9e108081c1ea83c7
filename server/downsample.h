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

class Downsampler {
 public:
  // `count` points with steps in [min_step, max_step] will be added in step order.
  Downsampler(int64_t count, int64_t min_step, int64_t max_step, int max_points);
  void Add(int64_t step, double value);
  // The kept points in step order; at most max_points of them.
  std::vector<std::pair<int64_t, double>> Finish();
  bool downsampled() const { return buckets_ > 0; }

 private:
  struct Bucket {
    int64_t min_step, max_step;
    double min_value, max_value;
  };
  void Emit(const Bucket& b);

  int64_t min_step_;
  double span_;
  int64_t buckets_;  // 0: keep every point
  int64_t current_ = -1;
  Bucket bucket_{};
  std::vector<std::pair<int64_t, double>> out_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_DOWNSAMPLE_H_
