#pragma once
/// The simulated sensors' delivery queue: samples taken in order, each
/// delivered once its due time has come, in a fixed ring (no allocation);
/// when it is full the oldest sample is lost.
#include <array>
#include <cstddef>

namespace gaze {

template <class T, std::size_t N>
class DelayLine {
 public:
  /// Queues x (the oldest is dropped when N are waiting).
  void push(const T& x) {
    if (tail_ - head_ == N) ++head_;  // overflow: the oldest is lost
    ring_[tail_ % N] = x;
    ++tail_;
  }
  /// Pops the oldest sample into out if due_s(sample) <= t_s (within 1e-12 s);
  /// false if none is waiting or it is not due yet.
  template <class DueS>
  bool pop_due(double t_s, DueS due_s, T& out) {
    if (head_ == tail_) return false;
    const T& x = ring_[head_ % N];
    if (due_s(x) > t_s + 1e-12) return false;
    out = x;
    ++head_;
    return true;
  }

 private:
  std::array<T, N> ring_{};
  std::size_t head_ = 0, tail_ = 0;
};

}  // namespace gaze
