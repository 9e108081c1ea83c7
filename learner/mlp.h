// Dense multilayer perceptrons with hand-written backprop, the Adam optimizer and the running
// input normalizer; templated on the scalar type so training runs in float and the gradient
// checks in double.
//
// Layout: one COLUMN per sample. An input batch is in × B, a layer's weights are out × in, its
// bias out × 1, so a layer is `z = W x + b` with one matrix product per batch.
//
// All parameters of a network live in one flat vector (weights then bias, layer by layer), and
// its gradients in a second vector of the same shape, so Adam, Polyak averaging and checkpoints
// each touch one contiguous block.
//
// Products: in float, every layer's product goes through kernels::Gemm (the machine's BLAS in
// float32, or bf16 on AMX tiles; set_precision) with the bias and ReLU fused into it, and the
// ReLU's backward mask into the input-gradient product; in double (the gradient checks) through
// Eigen, in the same order of operations.
//
// Thread safety: none of these classes is thread-safe; each run owns its own.
#ifndef NEEDLERL_LEARNER_MLP_H_
#define NEEDLERL_LEARNER_MLP_H_

#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

#include "learner/kernels.h"
#include "learner/rng.h"

namespace needlerl::learner {

template <typename S>
using MatrixT = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <typename S>
using VectorT = Eigen::Matrix<S, Eigen::Dynamic, 1>;

// What the last layer does: linear (critics) or tanh scaled to the action bound (actors).
enum class OutputKind { kLinear, kTanh };

// The fixed shape of a network. Hidden layers are ReLU.
struct MlpShape {
  int input_dim = 0;
  std::vector<int> hidden;
  int output_dim = 0;
  OutputKind output = OutputKind::kLinear;
  double output_scale = 1.0;  // tanh outputs are scaled to [-output_scale, output_scale]
};

// What Forward keeps for Backward, and Backward's work space. One per (network, batch size)
// use: after the first call at a given batch size, Forward and Backward allocate nothing.
template <typename S>
struct MlpCache {
  std::vector<MatrixT<S>> act;   // act[0]: the input (in × B); act[i]: output of layer i
  std::vector<MatrixT<S>> grad;  // grad[i]: dL/d(act[i]), masked in place to dL/dz for hidden i
};

template <typename S>
class Mlp {
 public:
  using Matrix = MatrixT<S>;
  using Vector = VectorT<S>;
  using MatrixMap = Eigen::Map<Matrix, Eigen::Unaligned>;
  using VectorMap = Eigen::Map<Vector, Eigen::Unaligned>;

  explicit Mlp(const MlpShape& shape) : shape_(shape) {
    dims_.push_back(shape.input_dim);
    for (int h : shape.hidden) dims_.push_back(h);
    dims_.push_back(shape.output_dim);
    int64_t offset = 0;
    for (int i = 0; i + 1 < static_cast<int>(dims_.size()); ++i) {
      w_offset_.push_back(offset);
      offset += static_cast<int64_t>(dims_[i]) * dims_[i + 1];
      b_offset_.push_back(offset);
      offset += dims_[i + 1];
    }
    params_ = Vector::Zero(offset);
    grads_ = Vector::Zero(offset);
  }

  const MlpShape& shape() const { return shape_; }
  // The precision and threads of the float products (see kernels.h); double ignores them.
  void set_precision(kernels::Precision precision) { precision_ = precision; }
  void set_threads(int threads) { threads_ = threads; }
  kernels::Precision precision() const { return precision_; }
  int num_layers() const { return static_cast<int>(w_offset_.size()); }
  int input_dim() const { return dims_.front(); }
  int output_dim() const { return dims_.back(); }

  // Initializes as PyTorch's nn.Linear does: W and b uniform in ±1/sqrt(fan_in).
  void Init(Rng& rng) {
    for (int i = 0; i < num_layers(); ++i) {
      const double bound = 1.0 / std::sqrt(static_cast<double>(dims_[i]));
      for (S& w : W(i).reshaped()) w = static_cast<S>(rng.Uniform(-bound, bound));
      for (S& b : B(i)) b = static_cast<S>(rng.Uniform(-bound, bound));
    }
  }

  // Layer i's weights (out × in) and bias (out), views into params().
  MatrixMap W(int i) { return MatrixMap(params_.data() + w_offset_[i], dims_[i + 1], dims_[i]); }
  VectorMap B(int i) { return VectorMap(params_.data() + b_offset_[i], dims_[i + 1]); }
  MatrixMap dW(int i) { return MatrixMap(grads_.data() + w_offset_[i], dims_[i + 1], dims_[i]); }
  VectorMap dB(int i) { return VectorMap(grads_.data() + b_offset_[i], dims_[i + 1]); }

  Vector& params() { return params_; }
  const Vector& params() const { return params_; }
  Vector& grads() { return grads_; }
  const Vector& grads() const { return grads_; }

  // Computes the output (out × B) of the batch x (in × B), keeping in `cache` what Backward needs.
  // The returned reference is cache.act.back().
  const Matrix& Forward(const Eigen::Ref<const Matrix>& x, MlpCache<S>& cache) {
    const int layers = num_layers();
    cache.act.resize(layers + 1);
    cache.grad.resize(layers + 1);
    cache.act[0] = x;
    for (int i = 0; i < layers; ++i) {
      Matrix& z = cache.act[i + 1];
      z.resize(dims_[i + 1], x.cols());
      const bool hidden = i + 1 < layers;
      if constexpr (std::is_same_v<S, float>) {
        // z = W x + b (out × in)(in × B), and ReLU for hidden layers, in one product.
        kernels::Gemm(precision_, kernels::Op::kN, kernels::Op::kN, dims_[i + 1], x.cols(),
                      dims_[i], W(i).data(), dims_[i + 1], cache.act[i].data(), dims_[i], z.data(),
                      dims_[i + 1], {.bias = B(i).data(), .relu = hidden}, threads_);
      } else {
        z.noalias() = W(i) * cache.act[i];  // (out × in)(in × B)
        z.colwise() += B(i);
        if (hidden) z = z.cwiseMax(S(0));  // ReLU(W x + b)
      }
      if (!hidden && shape_.output == OutputKind::kTanh) {
        const S scale = static_cast<S>(shape_.output_scale);
        z = (z.array().tanh() * scale).matrix();  // scale · tanh(W x + b)
      }
    }
    return cache.act.back();
  }

  // Given dL/d(output) (out × B) for the batch of the last Forward on `cache`, overwrites grads()
  // with dL/d(params) (unless want_param_grad is false) and, when want_input_grad, leaves
  // dL/d(input) (in × B) in cache.grad[0].
  void Backward(const Eigen::Ref<const Matrix>& grad_out, MlpCache<S>& cache, bool want_input_grad,
                bool want_param_grad = true) {
    const int layers = num_layers();
    Matrix& g_last = cache.grad[layers];
    if (shape_.output == OutputKind::kTanh) {
      // y = s·tanh(z)  =>  dy/dz = s·(1 − (y/s)²)
      const S scale = static_cast<S>(shape_.output_scale);
      const S inv_scale = S(1) / scale;
      g_last =
          (grad_out.array() * (scale * (S(1) - (cache.act[layers].array() * inv_scale).square())))
              .matrix();
    } else {
      g_last = grad_out;
    }
    for (int i = layers - 1; i >= 0; --i) {
      Matrix& gz = cache.grad[i + 1];  // dL/dz_i, out × B
      const int out = dims_[i + 1], in = dims_[i], batch = static_cast<int>(gz.cols());
      if (want_param_grad) {
        if constexpr (std::is_same_v<S, float>) {
          // dL/dW = dL/dz · xᵀ: (out × B)(B × in).
          kernels::Gemm(precision_, kernels::Op::kN, kernels::Op::kT, out, in, batch, gz.data(),
                        out, cache.act[i].data(), in, dW(i).data(), out, {}, threads_);
        } else {
          dW(i).noalias() = gz * cache.act[i].transpose();  // dL/dW = dL/dz · xᵀ
        }
        dB(i) = gz.rowwise().sum();  // dL/db = Σ_batch dL/dz
      }
      if (i == 0 && !want_input_grad) break;
      Matrix& gx = cache.grad[i];
      gx.resize(in, batch);
      if constexpr (std::is_same_v<S, float>) {
        // dL/dx = Wᵀ · dL/dz: (in × out)(out × B); below the first layer, masked by ReLU's
        // derivative (dL/dz = dL/dh where h = act[i] > 0, else 0).
        kernels::Gemm(precision_, kernels::Op::kT, kernels::Op::kN, in, batch, out, W(i).data(),
                      out, gz.data(), out, gx.data(), in,
                      {.mask = i > 0 ? cache.act[i].data() : nullptr}, threads_);
      } else {
        gx.noalias() = W(i).transpose() * gz;  // dL/dx = Wᵀ · dL/dz
        if (i > 0) {
          // ReLU: dL/dz = dL/dh where h > 0, else 0 (h is the layer's output act[i]).
          gx = (cache.act[i].array() > S(0)).select(gx, S(0));
        }
      }
    }
  }

 private:
  MlpShape shape_;
  std::vector<int> dims_;  // input, hidden..., output
  std::vector<int64_t> w_offset_;
  std::vector<int64_t> b_offset_;
  Vector params_;
  Vector grads_;
  kernels::Precision precision_ = kernels::Precision::kFp32;
  int threads_ = 1;
};

// Adam with its own step counter: bias correction advances once per Step.
struct AdamConfig {
  double lr = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
};

template <typename S>
class Adam {
 public:
  using Vector = VectorT<S>;
  Adam(int64_t size, const AdamConfig& config)
      : config_(config), m_(Vector::Zero(size)), v_(Vector::Zero(size)) {}

  // params -= lr · m̂ / (sqrt(v̂) + eps), with m̂ = m / (1 − β1ᵗ), v̂ = v / (1 − β2ᵗ).
  void Step(Vector& params, const Vector& grads) {
    ++t_;
    const S b1 = static_cast<S>(config_.beta1), b2 = static_cast<S>(config_.beta2);
    const S c1 = static_cast<S>(1.0 / (1.0 - std::pow(config_.beta1, static_cast<double>(t_))));
    const S c2 = static_cast<S>(1.0 / (1.0 - std::pow(config_.beta2, static_cast<double>(t_))));
    const S lr = static_cast<S>(config_.lr), eps = static_cast<S>(config_.eps);
    // One pass over the four arrays (they do not all fit in cache at once).
    S* p = params.data();
    const S* g = grads.data();
    S* m = m_.data();
    S* v = v_.data();
    const int64_t size = params.size();
    for (int64_t i = 0; i < size; ++i) {
      m[i] = b1 * m[i] + (S(1) - b1) * g[i];
      v[i] = b2 * v[i] + (S(1) - b2) * (g[i] * g[i]);
      p[i] -= lr * (m[i] * c1) / (std::sqrt(v[i] * c2) + eps);
    }
  }

  int64_t step() const { return t_; }
  void set_step(int64_t t) { t_ = t; }
  Vector& m() { return m_; }
  Vector& v() { return v_; }
  const Vector& m() const { return m_; }
  const Vector& v() const { return v_; }
  const AdamConfig& config() const { return config_; }

 private:
  AdamConfig config_;
  int64_t t_ = 0;
  Vector m_;
  Vector v_;
};

// Running mean and std of each input from sums and sums of squares (as the reference baselines):
// std = sqrt(max(eps², E[x²] − mean²)), eps = 0.01. Inputs are clipped to ±200 before both the
// statistics and normalizing, and the normalized values to ±5.
template <typename S>
class Normalizer {
 public:
  using Matrix = MatrixT<S>;
  using Vector = VectorT<S>;
  static constexpr double kEps = 0.01;
  static constexpr double kClipRaw = 200.0;
  static constexpr double kClipNormalized = 5.0;

  explicit Normalizer(int dim)
      : sum_(Eigen::VectorXd::Zero(dim)),
        sumsq_(Eigen::VectorXd::Zero(dim)),
        mean_(Vector::Zero(dim)),
        std_(Vector::Ones(dim)) {}

  int dim() const { return static_cast<int>(sum_.size()); }

  // Adds the columns of x (dim × n) to the sums; call RecomputeStats to use them.
  void Update(const Eigen::Ref<const Matrix>& x) {
    for (Eigen::Index j = 0; j < x.cols(); ++j) {
      const Eigen::VectorXd c =
          x.col(j).template cast<double>().cwiseMax(-kClipRaw).cwiseMin(kClipRaw);
      sum_ += c;
      sumsq_ += c.cwiseAbs2();
    }
    count_ += static_cast<double>(x.cols());
  }

  // mean = Σx / n, std = sqrt(max(eps², Σx²/n − mean²)); leaves (0, 1) while n = 0.
  void RecomputeStats() {
    if (count_ <= 0) return;
    const Eigen::VectorXd mean = sum_ / count_;
    const Eigen::VectorXd var = (sumsq_ / count_ - mean.cwiseAbs2()).cwiseMax(kEps * kEps);
    mean_ = mean.cast<S>();
    std_ = var.cwiseSqrt().cast<S>();
  }

  // out = clip((clip(x, ±200) − mean) / std, ±5), both dim × B. out may not alias x.
  template <typename In, typename Out>
  void Normalize(const Eigen::MatrixBase<In>& x, Eigen::MatrixBase<Out>& out) const {
    NormalizeRows(x, 0, out);
  }
  // The same for the rows [first, first + x.rows()) of the statistics: x is that slice of the
  // input (e.g. the goal part of [obs; goal]); out, x.rows() × B, may be a block of a matrix.
  template <typename In, typename Out>
  void NormalizeRows(const Eigen::MatrixBase<In>& x, Eigen::Index first,
                     Eigen::MatrixBase<Out>& out) const {
    const S clip_raw = static_cast<S>(kClipRaw), clip_n = static_cast<S>(kClipNormalized);
    const Eigen::Index n = x.rows();
    out.derived() =
        ((x.array().max(-clip_raw).min(clip_raw).colwise() - mean_.segment(first, n).array())
             .colwise() /
         std_.segment(first, n).array())
            .max(-clip_n)
            .min(clip_n)
            .matrix();
  }

  const Vector& mean() const { return mean_; }
  const Vector& std() const { return std_; }
  Eigen::VectorXd& sum() { return sum_; }
  Eigen::VectorXd& sumsq() { return sumsq_; }
  const Eigen::VectorXd& sum() const { return sum_; }
  const Eigen::VectorXd& sumsq() const { return sumsq_; }
  double count() const { return count_; }
  void set_count(double n) { count_ = n; }

 private:
  Eigen::VectorXd sum_;
  Eigen::VectorXd sumsq_;
  double count_ = 0;
  Vector mean_;
  Vector std_;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_MLP_H_
