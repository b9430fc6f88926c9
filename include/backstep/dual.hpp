// Forward-mode dual numbers of fixed size that nest: Dual<Dual<double, 3>, 5> carries second
// derivatives. No heap allocation: the derivative part is a std::array.
//
// A Dual<T, N> represents v + Σ_k d_k ε_k with ε_j ε_k = 0. Functions are overloaded in
// namespace backstep so that user code written as
//     using std::sqrt;  return sqrt(x);
// finds them by argument-dependent lookup for any nesting depth. Values are std::'s; where a
// derivative is not defined (abs at 0, hypot at the origin, pow's edges) each function states
// the convention it takes. A number may stand on either side of an operator or two-argument
// function, and Eigen matrices of duals mix with matrices of doubles (end of this file).
//
// Like double, a default-constructed Dual is uninitialized (Dual x{} or Dual x(0.0) is zero):
// nested duals are large (Dual<Dual<Dual<double, 13>, 11>, 6> is 9 KB), and zero-filling and
// copying them, not arithmetic, dominated the controller's time. The products and sums below
// write into their result directly, without temporaries of the full type.
//
// Nested layers are structurally sparse. A layer whose components are themselves duals records
// which d_k it holds (`has_derivative(k)`); the others are zero and their storage is left
// unwritten, so a constant or a value of few variables costs only what it uses to copy, add and
// multiply (on the EHSS controller most higher-order components are identically zero). Read
// nested components through derivative(k), or check has_derivative(k) before reading d[k].
// Innermost layers, Dual<double, N>, hold every d_k and are plain dense vectors.
//
// In a symmetric nest (every layer over the same N variables, seeded by set_symmetric_variable)
// each mixed partial is computed and stored once, at directions in non-increasing order; its
// first partials are read with symmetric_partial. Duals seeded otherwise are general nests,
// whose layers may differentiate different variables.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <ostream>
#include <stdexcept>
#include <type_traits>

#include <Eigen/Core>

namespace backstep {

template <class T, int N>
struct Dual;

/// is_dual<T>::value is true for any Dual<T, N>.
template <class T>
struct is_dual : std::false_type {};
template <class T, int N>
struct is_dual<Dual<T, N>> : std::true_type {};

namespace detail {
// A "passive" operand of Dual<T, N>: an arithmetic type or any scalar type nested inside T.
// Mixing with these never creates derivative terms, and keeps overloads unambiguous.
template <class U, class D>
struct is_passive_of : std::is_arithmetic<U> {};
template <class U, class T, int N>
struct is_passive_of<U, Dual<T, N>>
    : std::bool_constant<std::is_same_v<U, T> || is_passive_of<U, T>::value> {};
template <class U, class D>
inline constexpr bool is_passive_of_v = is_passive_of<std::decay_t<U>, D>::value;

// A set of directions 0..N-1 as bits.
template <int N>
using DirectionMask = std::conditional_t<(N <= 32), std::uint32_t, std::uint64_t>;
template <int N>
constexpr DirectionMask<N> all_directions() {
  using M = DirectionMask<N>;
  return N == 8 * static_cast<int>(sizeof(M)) ? ~M(0) : static_cast<M>((M(1) << N) - 1);
}
inline int lowest_set_bit(std::uint64_t mask) {
#if defined(__GNUC__) || defined(__clang__)
  return __builtin_ctzll(mask);
#else
  int k = 0;
  while (!(mask & 1u)) {
    mask >>= 1;
    ++k;
  }
  return k;
#endif
}
// f(k) for every set bit k of mask, lowest first.
template <class M, class F>
inline void for_each_set_bit(M mask, F&& f) {
  for (; mask != 0; mask &= mask - 1) f(lowest_set_bit(mask));
}

// Directions 0..last (all where last ≥ N - 1).
template <int N>
constexpr DirectionMask<N> directions_up_to(int last) {
  using M = DirectionMask<N>;
  return last + 1 >= N ? all_directions<N>() : static_cast<M>((M(1) << (last + 1)) - 1);
}
// Restricts x, at every nested layer, to the place of direction `last` in a symmetric nest.
template <class T>
void limit_directions(T& x, int last);

// Storage of Dual<T, N>: dense for arithmetic T; for nested T it also records which d_k are
// held, and copies only those.
template <class T, int N, bool Nested = is_dual<T>::value>
struct DualStorage {
  T v;
  std::array<T, N> d;
};
template <class T, int N>
struct DualStorage<T, N, true> {
  static_assert(N <= 64, "Dual: a nested layer has at most 64 directions");
  T v;
  std::array<T, N> d;
  DirectionMask<N> active;   // bit k set: d[k] is held; clear: d_k = 0, d[k] unspecified
  // The directions a result in this place may not hold (symmetric nests); stored as the
  // complement so that a zero-initialized dual (Dual x{}) allows every direction.
  DirectionMask<N> barred;

  DualStorage() = default;
  DualStorage(const DualStorage& other) : v(other.v), active(other.active), barred(other.barred) {
    copy_held(other);
  }
  DualStorage& operator=(const DualStorage& other) {
    v = other.v;
    active = other.active;
    barred = other.barred;
    copy_held(other);
    return *this;
  }

 private:
  void copy_held(const DualStorage& other) {
    for_each_set_bit(active, [&](int k) { d[k] = other.d[k]; });
  }
};
}  // namespace detail

template <class T, int N>
struct Dual : detail::DualStorage<T, N> {
  static_assert(N >= 0, "Dual: the number of derivative directions must be >= 0");
  using Scalar = T;
  using Mask = detail::DirectionMask<N>;
  static constexpr int kDirections = N;
  /// True for nested layers, which hold only their nonzero derivative components.
  static constexpr bool kSparse = is_dual<T>::value;

  using detail::DualStorage<T, N>::v;  ///< value
  using detail::DualStorage<T, N>::d;  ///< derivatives along the N seeded directions

  Dual() = default;  // uninitialized, like double
  /// A constant (all derivatives zero). Implicit so that literals mix with duals.
  template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual>, int> = 0>
  Dual(const U& value) {  // NOLINT(runtime/explicit)
    set_constant(value);
  }

  /// The independent variable number `direction` (0-based) with the given value.
  static Dual variable(const T& value, int direction) {
    Dual x(value);
    x.d[static_cast<std::size_t>(direction)] = T(1);
    if constexpr (kSparse) x.active = Mask(1) << direction;
    return x;
  }

  /// *this = value with all derivatives zero, written in place at every layer.
  template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual>, int> = 0>
  void set_constant(const U& value) {
    if constexpr (std::is_arithmetic_v<U> && is_dual<T>::value) {
      v.set_constant(value);
    } else {
      v = static_cast<T>(value);
    }
    if constexpr (kSparse) {
      this->active = 0;
      this->barred = 0;
    } else {
      d.fill(T(0));
    }
  }
  /// *this = the variable `value` seeded at `direction` in every layer (what nested
  /// variable() calls build), written in place.
  void set_variable(double value, int direction) {
    if constexpr (is_dual<T>::value) {
      v.set_variable(value, direction);
      d[static_cast<std::size_t>(direction)].set_constant(1.0);
      this->active = Mask(1) << direction;
      this->barred = 0;
    } else {
      v = value;
      d.fill(0.0);
      d[static_cast<std::size_t>(direction)] = 1.0;
    }
  }

  /// The same variable seeded for a symmetric nest (every layer differentiating the same N
  /// variables in the same order): each mixed partial is then computed and stored once, at
  /// the layers' directions in non-increasing order (d[k] of a layer holds directions ≤ k of
  /// the next), instead of once per ordering. Arithmetic on such duals keeps to that order by
  /// itself; read a first partial, whose own derivatives lie partly in other branches, with
  /// symmetric_partial().
  void set_symmetric_variable(double value, int direction) {
    if constexpr (is_dual<T>::value) {
      v.set_symmetric_variable(value, direction);
      T& one = d[static_cast<std::size_t>(direction)];
      one.set_constant(1.0);
      detail::limit_directions(one, direction);
      this->active = Mask(1) << direction;
      this->barred = 0;
    } else {
      set_variable(value, direction);
    }
  }

  /// Is d_k possibly nonzero (held)? Always true for innermost layers.
  bool has_derivative(int k) const {
    if constexpr (kSparse) {
      return (this->active >> k) & 1u;
    } else {
      (void)k;
      return true;
    }
  }
  /// d_k, zero where it is not held.
  T derivative(int k) const { return has_derivative(k) ? d[k] : T(0.0); }
  /// The directions whose d_k is held (all, for innermost layers).
  Mask held_directions() const {
    if constexpr (kSparse) {
      return this->active;
    } else {
      return detail::all_directions<N>();
    }
  }
  /// The directions a result computed in this place may hold: all, except in symmetric nests.
  Mask allowed_directions() const {
    if constexpr (kSparse) {
      return detail::all_directions<N>() & ~this->barred;
    } else {
      return detail::all_directions<N>();
    }
  }
  /// Declares the held directions after writing d[k] for exactly those (no-op when dense),
  /// and the directions allowed in this place (all unless given).
  void set_held_directions(Mask mask, Mask allowed = detail::all_directions<N>()) {
    if constexpr (kSparse) {
      this->active = mask;
      this->barred = detail::all_directions<N>() & ~allowed;
    }
    (void)mask;
    (void)allowed;
  }

  Dual& operator+=(const Dual& b);
  Dual& operator-=(const Dual& b);
  Dual& operator*=(const Dual& b);
  Dual& operator/=(const Dual& b);
  template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual>, int> = 0>
  Dual& operator+=(const U& b) {
    v += b;
    return *this;
  }
  template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual>, int> = 0>
  Dual& operator-=(const U& b) {
    v -= b;
    return *this;
  }
  template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual>, int> = 0>
  Dual& operator*=(const U& b);
  template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual>, int> = 0>
  Dual& operator/=(const U& b) {
    const T inv = T(1) / T(b);  // formed before *this changes, so b may be part of it
    scale_by(inv);
    return *this;
  }

 private:
  // *this *= s for an s that is not part of *this.
  template <class U>
  void scale_by(const U& s);
};

namespace detail {
// f(k) for every direction k in `mask`: a plain loop over all N for dense layers (the mask is
// then all of them), the set bits for sparse ones.
template <class D, class F>
inline void for_each_direction(typename D::Mask mask, F&& f) {
  if constexpr (D::kSparse) {
    for_each_set_bit(mask, f);
  } else {
    (void)mask;
    for (int k = 0; k < D::kDirections; ++k) f(k);
  }
}
template <class D>
constexpr bool holds(typename D::Mask mask, int k) {
  if constexpr (D::kSparse) {
    return (mask >> k) & 1u;
  } else {
    (void)mask;
    (void)k;
    return true;
  }
}

#if defined(__GNUC__) || defined(__clang__)
#define BACKSTEP_ALWAYS_INLINE inline __attribute__((always_inline))
#define BACKSTEP_NOINLINE_ATTRIBUTE __attribute__((noinline))
#else
#define BACKSTEP_ALWAYS_INLINE inline
#define BACKSTEP_NOINLINE_ATTRIBUTE
#endif
#ifndef BACKSTEP_NOINLINE
#define BACKSTEP_NOINLINE BACKSTEP_NOINLINE_ATTRIBUTE
#endif

// Kernels writing into `out` at any nesting depth, with no temporary of the full type.
// `out` must not alias an operand.

// The product kernels (kSign = +1 or -1, s arithmetic):
//     assign_product<kSign>(out, a, b):  out  = kSign · a · b
//     add_product<kSign>(out, a, b):     out += kSign · a · b
//     add_scaled_product(out, s, a, b):  out += s · a · b
// They are inlined down to the innermost (dense) layer, which is then a short vector loop
// inside the sparse layer's loop over its held directions; the sparse layers are functions.
// Underneath, one kernel per form takes the factor as a type: Sign<kSign> or Scale.
template <int kSign>
struct Sign {
  template <class U>
  constexpr U operator()(const U& x) const {
    return kSign > 0 ? x : -x;
  }
};
struct Scale {
  double s;
  template <class U>
  constexpr U operator()(const U& x) const {
    return s * x;
  }
};

// Innermost layers, Dual<double, N>: out.d[k] = f(k) for every component. The loop writes a
// local array, copied into `out` after it, so the compiler needs no proof that `out` does not
// overlap what f reads (restrict would be lost once these are inlined into the sparse layers'
// loops): it then emits vector code instead of scalar code that reloads the operands after
// every store (docs/performance.md).
template <class T, class F>
BACKSTEP_ALWAYS_INLINE void dense_assign(T& out, F&& f) {
  decltype(out.d) result;
  for (int k = 0; k < T::kDirections; ++k) result[k] = f(k);
  out.d = result;
}

// out = factor(a · b) (kAccumulate false) or out += factor(a · b).
template <bool kAccumulate, class T, class Factor>
BACKSTEP_ALWAYS_INLINE void product_kernel(T& out, const T& a, const T& b, Factor factor);

template <bool kAccumulate, class T, class Factor>
void sparse_product_kernel(T& out, const T& a, const T& b, Factor factor) {
  // In a symmetric nest a d[k] holds directions ≤ k only: the allowed masks are ANDed.
  const auto allowed = a.allowed_directions() & b.allowed_directions() &
                       (kAccumulate ? out.allowed_directions() : detail::all_directions<T::kDirections>());
  const auto ma = a.held_directions() & allowed, mb = b.held_directions() & allowed;
  const auto mo = kAccumulate ? out.held_directions() : typename T::Mask(0);
  for_each_direction<T>(ma | mb, [&](int k) {
    const bool in_a = holds<T>(ma, k), in_b = holds<T>(mb, k);
    if (holds<T>(mo, k)) {
      if (in_a) product_kernel<true>(out.d[k], a.d[k], b.v, factor);
      if (in_b) product_kernel<true>(out.d[k], a.v, b.d[k], factor);
    } else if (in_a) {
      product_kernel<false>(out.d[k], a.d[k], b.v, factor);
      if (in_b) product_kernel<true>(out.d[k], a.v, b.d[k], factor);
    } else {
      product_kernel<false>(out.d[k], a.v, b.d[k], factor);
    }
  });
  out.set_held_directions(mo | ma | mb, allowed);
  product_kernel<kAccumulate>(out.v, a.v, b.v, factor);
}

template <bool kAccumulate, class T, class Factor>
BACKSTEP_ALWAYS_INLINE void product_kernel(T& out, const T& a, const T& b, Factor factor) {
  if constexpr (!is_dual<T>::value) {
    if constexpr (kAccumulate) {
      out += factor(a * b);
    } else {
      out = factor(a * b);
    }
  } else if constexpr (T::kSparse) {
    sparse_product_kernel<kAccumulate>(out, a, b, factor);
  } else {  // innermost layer: T::Scalar is arithmetic
    const auto av = a.v, bv = b.v;
    if constexpr (kAccumulate) {
      dense_assign(out, [&](int k) { return out.d[k] + factor(a.d[k] * bv + av * b.d[k]); });
      out.v += factor(av * bv);
    } else {
      dense_assign(out, [&](int k) { return factor(a.d[k] * bv + av * b.d[k]); });
      out.v = factor(av * bv);
    }
  }
}

template <int kSign = +1, class T>
BACKSTEP_ALWAYS_INLINE void assign_product(T& out, const T& a, const T& b) {
  product_kernel<false>(out, a, b, Sign<kSign>{});
}
template <int kSign = +1, class T>
BACKSTEP_ALWAYS_INLINE void add_product(T& out, const T& a, const T& b) {
  product_kernel<true>(out, a, b, Sign<kSign>{});
}
template <class T>
BACKSTEP_ALWAYS_INLINE void add_scaled_product(T& out, double s, const T& a, const T& b) {
  product_kernel<true>(out, a, b, Scale{s});
}

// Linear kernels, inlined like the products down to the innermost layer:
//     assign_scaled(out, s, a):        out  = s · a   (s arithmetic)
//     add_scaled(out, s, a):           out += s · a
//     assign_sum<kSign>(out, a, b):    out  = a + kSign · b
//     accumulate<kSign>(a, b):         a   += kSign · b   (a may be b)
template <class T>
BACKSTEP_ALWAYS_INLINE void assign_scaled(T& out, double s, const T& a);

template <class T>
void sparse_assign_scaled(T& out, double s, const T& a) {
  const auto ma = a.held_directions();
  for_each_direction<T>(ma, [&](int k) { assign_scaled(out.d[k], s, a.d[k]); });
  out.set_held_directions(ma, a.allowed_directions());
  assign_scaled(out.v, s, a.v);
}
template <class T>
BACKSTEP_ALWAYS_INLINE void assign_scaled(T& out, double s, const T& a) {
  if constexpr (!is_dual<T>::value) {
    out = s * a;
  } else if constexpr (T::kSparse) {
    sparse_assign_scaled(out, s, a);
  } else {
    dense_assign(out, [&](int k) { return s * a.d[k]; });
    out.v = s * a.v;
  }
}

// out += factor(a), for accumulate and add_scaled (out may be a).
template <class T, class Factor>
void add_kernel(T& out, const T& a, Factor factor) {
  if constexpr (!is_dual<T>::value) {
    out += factor(a);
  } else if constexpr (T::kSparse) {
    const auto allowed = out.allowed_directions() & a.allowed_directions();
    const auto mo = out.held_directions(), ma = a.held_directions() & allowed;
    for_each_direction<T>(ma, [&](int k) {
      if (holds<T>(mo, k)) {
        add_kernel(out.d[k], a.d[k], factor);
      } else {
        assign_scaled(out.d[k], factor(1.0), a.d[k]);
      }
    });
    out.set_held_directions(mo | ma, allowed);
    add_kernel(out.v, a.v, factor);
  } else {
    dense_assign(out, [&](int k) { return out.d[k] + factor(a.d[k]); });
    out.v += factor(a.v);
  }
}
template <class T>
BACKSTEP_ALWAYS_INLINE void add_scaled(T& out, double s, const T& a) {
  add_kernel(out, a, Scale{s});
}
template <int kSign, class T>
BACKSTEP_ALWAYS_INLINE void accumulate(T& a, const T& b) {
  add_kernel(a, b, Sign<kSign>{});
}

template <int kSign, class T>
BACKSTEP_ALWAYS_INLINE void assign_sum(T& out, const T& a, const T& b);

template <int kSign, class T>
void sparse_assign_sum(T& out, const T& a, const T& b) {
  const auto allowed = a.allowed_directions() & b.allowed_directions();
  const auto ma = a.held_directions() & allowed, mb = b.held_directions() & allowed;
  for_each_direction<T>(ma | mb, [&](int k) {
    if (!holds<T>(mb, k)) {
      out.d[k] = a.d[k];
    } else if (!holds<T>(ma, k)) {
      assign_scaled(out.d[k], double(kSign), b.d[k]);
    } else {
      assign_sum<kSign>(out.d[k], a.d[k], b.d[k]);
    }
  });
  out.set_held_directions(ma | mb, allowed);
  assign_sum<kSign>(out.v, a.v, b.v);
}
template <int kSign, class T>
BACKSTEP_ALWAYS_INLINE void assign_sum(T& out, const T& a, const T& b) {
  if constexpr (!is_dual<T>::value) {
    out = a + Sign<kSign>{}(b);
  } else if constexpr (T::kSparse) {
    sparse_assign_sum<kSign>(out, a, b);
  } else {
    dense_assign(out, [&](int k) { return a.d[k] + Sign<kSign>{}(b.d[k]); });
    out.v = a.v + Sign<kSign>{}(b.v);
  }
}

}  // namespace detail

template <class T, int N>
Dual<T, N>& Dual<T, N>::operator+=(const Dual& b) {
  detail::accumulate<+1>(*this, b);
  return *this;
}
template <class T, int N>
Dual<T, N>& Dual<T, N>::operator-=(const Dual& b) {
  detail::accumulate<-1>(*this, b);
  return *this;
}

namespace detail {
// Does `part` lie inside the storage of `whole` (x.v, x.d[k], x.d[k].v, ...)?
template <class U, class D>
bool lies_within(const U& part, const D& whole) {
  using Byte = const unsigned char*;
  const Byte p = reinterpret_cast<Byte>(std::addressof(part));
  const Byte w = reinterpret_cast<Byte>(std::addressof(whole));
  return !std::less<Byte>()(p, w) && std::less<Byte>()(p, w + sizeof(D));
}
}  // namespace detail

template <class T, int N>
template <class U>
void Dual<T, N>::scale_by(const U& s) {
  v *= s;
  detail::for_each_direction<Dual>(held_directions(), [&](int k) { d[k] *= s; });
}

// b may be a component of *this (x *= x.v, x *= x.d[k]), which the first write would change:
// a number is read once into a local, a nested scalar is copied only when it lies inside *this.
template <class T, int N>
template <class U, std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int>>
Dual<T, N>& Dual<T, N>::operator*=(const U& b) {
  if constexpr (std::is_arithmetic_v<U>) {
    const U s = b;
    scale_by(s);
  } else if (detail::lies_within(b, *this)) {
    const U s = b;
    scale_by(s);
  } else {
    scale_by(b);
  }
  return *this;
}

namespace detail {
// out = a / b, written into out (which must not alias a or b):
//     (a/b).v = a.v / b.v,   (a/b).d_k = a.d_k / b.v - (a.v / b.v²) b.d_k
template <class T>
void assign_quotient(T& out, const T& a, const T& b) {
  if constexpr (!is_dual<T>::value) {
    out = a / b;
  } else if constexpr (!T::kSparse) {
    const auto inverse = 1.0 / b.v, value = a.v * inverse, slope = value * inverse;
    dense_assign(out, [&](int k) { return inverse * a.d[k] - slope * b.d[k]; });
    out.v = value;
  } else {
    using Inner = typename T::Scalar;
    Inner inverse, slope;  // 1 / b.v and (a/b).v / b.v
    assign_quotient(inverse, Inner(1.0), b.v);
    assign_product(out.v, a.v, inverse);
    assign_product(slope, out.v, inverse);
    const auto allowed = a.allowed_directions() & b.allowed_directions();
    const auto ma = a.held_directions() & allowed, mb = b.held_directions() & allowed;
    for_each_direction<T>(ma | mb, [&](int k) {
      if (holds<T>(ma, k)) {
        assign_product(out.d[k], inverse, a.d[k]);
        if (holds<T>(mb, k)) add_product<-1>(out.d[k], slope, b.d[k]);
      } else {
        assign_product<-1>(out.d[k], slope, b.d[k]);
      }
    });
    out.set_held_directions(ma | mb, allowed);
  }
}
}  // namespace detail

template <class T, int N>
Dual<T, N>& Dual<T, N>::operator/=(const Dual& b) {
  const Dual numerator = *this;
  // x /= x: the quotient is written into x, so both operands are read from the copy.
  detail::assign_quotient(*this, numerator, &b == this ? numerator : b);
  return *this;
}

template <class T, int N>
Dual<T, N>& Dual<T, N>::operator*=(const Dual& b) {
  Dual product;
  detail::assign_product(product, *this, b);
  return *this = product;
}

// ---- value access ---------------------------------------------------------------------------

/// The innermost (double) value of a possibly nested dual; identity for plain numbers.
template <class T>
constexpr double value_of(const T& x) {
  if constexpr (is_dual<T>::value) {
    return value_of(x.v);
  } else {
    return static_cast<double>(x);
  }
}

// ---- symmetric nests -------------------------------------------------------------------------

namespace detail {
template <class T>
void limit_directions(T& x, int last) {
  if constexpr (is_dual<T>::value && T::kSparse) {
    x.barred = all_directions<T::kDirections>() & ~directions_up_to<T::kDirections>(last);
    limit_directions(x.v, last);
    for_each_set_bit(x.held_directions(), [&](int k) { limit_directions(x.d[k], k < last ? k : last); });
  }
}
template <class T>
constexpr bool is_sparse_dual() {
  if constexpr (is_dual<T>::value) {
    return T::kSparse;
  } else {
    return false;
  }
}
template <class T>
constexpr bool is_uniform_nest() {
  if constexpr (is_dual<T>::value && is_dual<typename T::Scalar>::value) {
    return T::kDirections == T::Scalar::kDirections && is_uniform_nest<typename T::Scalar>();
  } else {
    return true;
  }
}
}  // namespace detail

/// out = ∂a/∂v_j for a dual `a` of a symmetric nest (seeded by set_symmetric_variable), with
/// every derivative of out's layers: a.d[j] holds those along directions ≤ j, and the others,
/// ∂²a/∂v_m∂v_j for m > j and higher, are read where the nest stores them, from a.d[m]. It is
/// a.d[j] (0 where not held) at depth 1 and 2, whose innermost layer holds every direction.
template <class T, int N>
void symmetric_partial(const Dual<T, N>& a, int j, T& out) {
  static_assert(detail::is_uniform_nest<Dual<T, N>>(),
                "symmetric_partial: every layer of a symmetric nest has the same directions");
  if constexpr (!detail::is_sparse_dual<T>()) {
    if (j >= 0 && j < N && a.has_derivative(j)) {
      out = a.d[j];
    } else {
      out = T(0.0);
    }
  } else {
    using Mask = typename T::Mask;
    symmetric_partial(a.v, j, out.v);
    const Mask limit = a.allowed_directions() & detail::all_directions<N>();
    const Mask up_to_j = detail::directions_up_to<N>(j);
    const Mask in_j = a.has_derivative(j) ? a.d[j].held_directions() : Mask(0);
    Mask held = 0;
    detail::for_each_set_bit(((in_j & up_to_j) | (a.held_directions() & ~up_to_j)) & limit, [&](int m) {
      if (m <= j) {
        out.d[m] = a.d[j].d[m];
      } else if (a.d[m].has_derivative(j)) {
        symmetric_partial(a.d[m], j, out.d[m]);
      } else {
        return;
      }
      held |= Mask(1) << m;
    });
    out.set_held_directions(held, limit);
  }
}

// ---- arithmetic -----------------------------------------------------------------------------

template <class T, int N>
Dual<T, N> operator+(const Dual<T, N>& a) { return a; }
template <class T, int N>
Dual<T, N> operator-(const Dual<T, N>& a) {
  Dual<T, N> r;
  detail::assign_scaled(r, -1.0, a);
  return r;
}

template <class T, int N>
Dual<T, N> operator+(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r;
  detail::assign_sum<+1>(r, a, b);
  return r;
}
template <class T, int N>
Dual<T, N> operator-(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r;
  detail::assign_sum<-1>(r, a, b);
  return r;
}
template <class T, int N>
Dual<T, N> operator*(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r;
  detail::assign_product(r, a, b);
  return r;
}
template <class T, int N>
Dual<T, N> operator/(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r;
  detail::assign_quotient(r, a, b);
  return r;
}

#define BACKSTEP_DUAL_PASSIVE_OPS(OP)                                                     \
  template <class T, int N, class U,                                                      \
            std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>            \
  Dual<T, N> operator OP(Dual<T, N> a, const U& b) {                                      \
    a OP## = b;                                                                           \
    return a;                                                                             \
  }
BACKSTEP_DUAL_PASSIVE_OPS(+)
BACKSTEP_DUAL_PASSIVE_OPS(-)
BACKSTEP_DUAL_PASSIVE_OPS(/)
#undef BACKSTEP_DUAL_PASSIVE_OPS

template <class T, int N, class U,
          std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>
Dual<T, N> operator*(const Dual<T, N>& a, const U& b) {
  Dual<T, N> r;
  if constexpr (std::is_arithmetic_v<U>) {
    detail::assign_scaled(r, static_cast<double>(b), a);
  } else {
    r.v = a.v * b;
    detail::for_each_direction<Dual<T, N>>(a.held_directions(),
                                           [&](int k) { r.d[k] = a.d[k] * b; });
    r.set_held_directions(a.held_directions(), a.allowed_directions());
  }
  return r;
}

template <class T, int N, class U,
          std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>
Dual<T, N> operator+(const U& a, Dual<T, N> b) {
  b += a;
  return b;
}
template <class T, int N, class U,
          std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>
Dual<T, N> operator-(const U& a, const Dual<T, N>& b) {
  Dual<T, N> r = -b;
  r += a;
  return r;
}
template <class T, int N, class U,
          std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>
Dual<T, N> operator*(const U& a, const Dual<T, N>& b) {
  return b * a;
}
template <class T, int N, class U,
          std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>
Dual<T, N> operator/(const U& a, const Dual<T, N>& b) {
  Dual<T, N> r;
  r.v = T(a) / b.v;
  const T scale = -r.v / b.v;  // d(a/b) = -a/b² db
  detail::for_each_direction<Dual<T, N>>(
      b.held_directions(), [&](int k) { detail::assign_product(r.d[k], scale, b.d[k]); });
  r.set_held_directions(b.held_directions(), b.allowed_directions());
  return r;
}

// Comparisons act on values: piecewise definitions (if x < 0 ...) pick the branch of the point.
#define BACKSTEP_DUAL_COMPARE(OP)                                                          \
  template <class T, int N>                                                                \
  constexpr bool operator OP(const Dual<T, N>& a, const Dual<T, N>& b) { return a.v OP b.v; } \
  template <class T, int N, class U,                                                       \
            std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>             \
  constexpr bool operator OP(const Dual<T, N>& a, const U& b) { return a.v OP b; }         \
  template <class T, int N, class U,                                                       \
            std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>             \
  constexpr bool operator OP(const U& a, const Dual<T, N>& b) { return a OP b.v; }
BACKSTEP_DUAL_COMPARE(<)
BACKSTEP_DUAL_COMPARE(<=)
BACKSTEP_DUAL_COMPARE(>)
BACKSTEP_DUAL_COMPARE(>=)
BACKSTEP_DUAL_COMPARE(==)
BACKSTEP_DUAL_COMPARE(!=)
#undef BACKSTEP_DUAL_COMPARE

template <class T, int N>
std::ostream& operator<<(std::ostream& os, const Dual<T, N>& a) {
  os << '(' << a.v << ';';
  for (int k = 0; k < N; ++k) os << ' ' << a.derivative(k);
  return os << ')';
}

// ---- elementary functions -------------------------------------------------------------------
// Each applies the chain rule f(a) = f(a.v) + f'(a.v) Σ a.d_k ε_k, evaluating f and f' at the
// next-inner scalar type, which recurses through any nesting depth.

// Where f' is infinite (sqrt at 0, asin and acos at ±1) the directions along which a has a
// zero derivative get 0 · inf = NaN, as in Ceres and Stan; pow skips them, since its edges are
// ordinary values of std::pow.

namespace detail {
// A component known to be zero: an innermost 0.0 (a nested component counts as nonzero).
template <class T>
constexpr bool is_zero(const T& x) {
  if constexpr (is_dual<T>::value) {
    (void)x;
    return false;
  } else {
    return x == T(0);
  }
}

template <class T, int N>
Dual<T, N> chain(const Dual<T, N>& a, const T& f, const T& df) {
  Dual<T, N> r;
  r.v = f;
  for_each_direction<Dual<T, N>>(a.held_directions(),
                                 [&](int k) { assign_product(r.d[k], df, a.d[k]); });
  r.set_held_directions(a.held_directions(), a.allowed_directions());
  return r;
}
}  // namespace detail

namespace detail::elementary {
// What the functions below call on a double; for a nested dual, ordinary lookup finds this
// file's own overloads.
using std::atan;
using std::cbrt;
using std::cos;
using std::cosh;
using std::exp;
using std::expm1;
using std::log;
using std::log1p;
using std::sin;
using std::sinh;
using std::sqrt;
using std::tan;
using std::tanh;
}  // namespace detail::elementary

// The elementary functions of one argument, r = f(a) with r' = f'(a)·a', one line each: in the
// derivative, `x` is a's value and `f` the function's value there.
#define BACKSTEP_DUAL_UNARY(NAME, DERIVATIVE) \
  template <class T, int N>                   \
  Dual<T, N> NAME(const Dual<T, N>& a) {      \
    using namespace detail::elementary;       \
    const T& x = a.v;                         \
    const T f = NAME(x);                      \
    return detail::chain(a, f, DERIVATIVE);   \
  }
BACKSTEP_DUAL_UNARY(sqrt, T(0.5) / f)
BACKSTEP_DUAL_UNARY(cbrt, T(1) / (T(3) * f * f))
BACKSTEP_DUAL_UNARY(exp, f)
BACKSTEP_DUAL_UNARY(expm1, exp(x))
BACKSTEP_DUAL_UNARY(log, T(1) / x)
BACKSTEP_DUAL_UNARY(log1p, T(1) / (T(1) + x))
BACKSTEP_DUAL_UNARY(sin, cos(x))
BACKSTEP_DUAL_UNARY(cos, -sin(x))
BACKSTEP_DUAL_UNARY(tan, T(1) + f * f)
BACKSTEP_DUAL_UNARY(atan, T(1) / (T(1) + x * x))
BACKSTEP_DUAL_UNARY(sinh, cosh(x))
BACKSTEP_DUAL_UNARY(cosh, sinh(x))
BACKSTEP_DUAL_UNARY(tanh, T(1) - f * f)
#undef BACKSTEP_DUAL_UNARY
namespace detail {
// 1 - x², valued as (1 - x)(1 + x) (exact near |x| = 1) with derivative -2x (exact near 0,
// where (1 - x)(1 + x) differentiated would lose -2x to 1 ± x rounding to 1).
template <class S>
S one_minus_square(const S& x) {
  if constexpr (is_dual<S>::value) {
    using T = typename S::Scalar;
    return chain(x, one_minus_square(x.v), T(-2.0 * x.v));
  } else {
    return (1 - x) * (1 + x);
  }
}
}  // namespace detail

/// asin, acos: the derivatives ±1/√(1 - a²) are infinite at a = ±1.
template <class T, int N>
Dual<T, N> asin(const Dual<T, N>& a) {
  using std::asin;
  using std::sqrt;
  return detail::chain(a, asin(a.v), T(1) / sqrt(detail::one_minus_square(a.v)));
}
template <class T, int N>
Dual<T, N> acos(const Dual<T, N>& a) {
  using std::acos;
  using std::sqrt;
  return detail::chain(a, acos(a.v), T(-1) / sqrt(detail::one_minus_square(a.v)));
}
template <class T, int N>
Dual<T, N> log2(const Dual<T, N>& a) {
  using std::log2;
  return detail::chain(a, log2(a.v), T(1) / (a.v * 0.69314718055994530942));  // ln 2
}
template <class T, int N>
Dual<T, N> log10(const Dual<T, N>& a) {
  using std::log10;
  return detail::chain(a, log10(a.v), T(1) / (a.v * 2.30258509299404568402));  // ln 10
}
template <class T, int N>
Dual<T, N> erf(const Dual<T, N>& a) {
  using std::erf;
  using std::exp;
  return detail::chain(a, erf(a.v), 1.12837916709551257390 * exp(-a.v * a.v));  // 2/√π
}
/// |a|, its derivative copysign(1, a): the sign bit decides, so +1 at +0, -1 at -0, and at a
/// NaN value ±1 by its sign bit (the value stays NaN). That is Ceres' Jet convention and the
/// generated path's (codegen: d|a| = unit_sign(a)); Stan and autodiff take 0 at 0.
template <class T, int N>
Dual<T, N> abs(const Dual<T, N>& a) {
  using std::signbit;
  return signbit(value_of(a)) ? -a : a;  // -(-0) is +0: the value is std::abs's
}
template <class T, int N>
Dual<T, N> fabs(const Dual<T, N>& a) {
  return abs(a);
}
/// |a| with the sign of b: a's derivatives, negated where the sign bits of a and b differ
/// (as std::copysign reads them; the generated path's rule). b enters only through its sign, also
/// at b = ±0, where the value jumps by 2|a|: there Ceres returns |a|·δ(b)·db (∞, or NaN where
/// db = 0); this library keeps b's derivative 0, the one-sided derivative of either side.
template <class T, int N>
Dual<T, N> copysign(const Dual<T, N>& a, const Dual<T, N>& b) {
  using std::copysign;
  using std::signbit;
  Dual<T, N> r = (signbit(value_of(a)) != signbit(value_of(b))) ? -a : a;
  r.v = copysign(a.v, b.v);
  return r;
}
/// The smaller (larger) argument with its derivatives; a NaN argument is ignored as by
/// std::fmin (std::fmax); on a tie the first argument's derivatives are taken.
template <class T, int N>
Dual<T, N> fmin(const Dual<T, N>& a, const Dual<T, N>& b) {
  using std::isnan;
  return (b < a || isnan(value_of(a))) ? b : a;
}
template <class T, int N>
Dual<T, N> fmax(const Dual<T, N>& a, const Dual<T, N>& b) {
  using std::isnan;
  return (b > a || isnan(value_of(a))) ? b : a;
}

namespace detail {
/// r.d = ca·a.d + cb·b.d in every direction a or b holds, and r holds those: the chain rule of
/// r = f(a, b) with ∂f/∂a = ca, ∂f/∂b = cb (a's term first, so that the sum's rounding is fixed).
template <class T, int N>
void set_binary_partials(Dual<T, N>& r, const T& ca, const Dual<T, N>& a, const T& cb, const Dual<T, N>& b) {
  using D = Dual<T, N>;
  const auto ma = a.held_directions(), mb = b.held_directions();
  for_each_direction<D>(ma | mb, [&](int k) {
    if (!holds<D>(ma, k)) {
      assign_product(r.d[k], cb, b.d[k]);
    } else {
      assign_product(r.d[k], ca, a.d[k]);
      if (holds<D>(mb, k)) add_product(r.d[k], cb, b.d[k]);
    }
  });
  r.set_held_directions(ma | mb, a.allowed_directions() & b.allowed_directions());
}
}  // namespace detail

/// a^b. The value is std::pow's everywhere (0^0 = 1, negative bases with integer exponents);
/// a direction along which a (or b) has a zero derivative gets no term from it, so that the
/// partials' infinities and NaNs at the edges stay out of directions that do not move them:
///     ∂/∂a = b a^(b-1), taken as 0 at a = b = 0 (a^0 ≡ 1);
///     ∂/∂b = a^b log a, taken as 0 where a^b = 0 (0^b ≡ 0 for b > 0, CppAD's azmul
///            convention; Stan zeroes both partials at a = 0); NaN for a < 0, where a^b is
///            real only at integer b.
template <class T, int N>
Dual<T, N> pow(const Dual<T, N>& a, const Dual<T, N>& b) {
  using std::log;
  using std::pow;
  using D = Dual<T, N>;
  D r;
  r.v = pow(a.v, b.v);
  const auto ma = a.held_directions(), mb = b.held_directions();
  T da, db;
  if (ma != 0) {
    if (value_of(a) == 0.0 && value_of(b) == 0.0) {
      da = T(0.0);
    } else {
      da = b.v * pow(a.v, b.v - 1.0);
    }
  }
  if (mb != 0) {
    if (value_of(r.v) == 0.0) {
      db = T(0.0);
    } else {
      db = r.v * log(a.v);
    }
  }
  typename D::Mask held = 0;
  detail::for_each_direction<D>(ma | mb, [&](int k) {
    const bool use_a = detail::holds<D>(ma, k) && !detail::is_zero(a.d[k]);
    const bool use_b = detail::holds<D>(mb, k) && !detail::is_zero(b.d[k]);
    if (use_a) {
      detail::assign_product(r.d[k], da, a.d[k]);
      if (use_b) detail::add_product(r.d[k], db, b.d[k]);
    } else if (use_b) {
      detail::assign_product(r.d[k], db, b.d[k]);
    } else {
      if constexpr (!D::kSparse) r.d[k] = T(0.0);
      return;
    }
    held |= typename D::Mask(1) << k;
  });
  r.set_held_directions(held, a.allowed_directions() & b.allowed_directions());
  return r;
}
/// atan2(y, x). ∂/∂y = x/r², ∂/∂x = -y/r² are formed as (x/r)/r with r = hypot(x, y), finite
/// wherever they are representable (x² + y² itself over- and underflows). At (0, 0), where
/// atan2 is discontinuous, they are NaN.
template <class T, int N>
Dual<T, N> atan2(const Dual<T, N>& y, const Dual<T, N>& x) {
  using std::atan2;
  using std::hypot;
  Dual<T, N> r;
  r.v = atan2(y.v, x.v);
  const T h = hypot(x.v, y.v);
  detail::set_binary_partials(r, -((y.v / h) / h), x, (x.v / h) / h, y);
  return r;
}
/// √(x² + y²) without over- or underflow: the value is std::hypot's and the partials x/h, y/h
/// are bounded by 1. At (0, 0), where hypot is not differentiable, every derivative is 0 (the
/// minimum-norm subgradient, as safe-norm implementations take it; Ceres, Stan and autodiff
/// give 0/0 = NaN).
template <class T, int N>
Dual<T, N> hypot(const Dual<T, N>& x, const Dual<T, N>& y) {
  using std::hypot;
  using D = Dual<T, N>;
  D r;
  r.v = hypot(x.v, y.v);
  if (value_of(r.v) == 0.0) {
    if constexpr (D::kSparse) {
      r.set_held_directions(0);
    } else {
      r.d.fill(T(0.0));
    }
    return r;
  }
  detail::set_binary_partials(r, x.v / r.v, x, y.v / r.v, y);
  return r;
}

// Mixed calls: a number (or a scalar nested inside T) is a constant dual.
#define BACKSTEP_DUAL_MIXED_BINARY(NAME)                                               \
  template <class T, int N, class U,                                                   \
            std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>         \
  Dual<T, N> NAME(const Dual<T, N>& a, const U& b) {                                   \
    return NAME(a, Dual<T, N>(b));                                                     \
  }                                                                                    \
  template <class T, int N, class U,                                                   \
            std::enable_if_t<detail::is_passive_of_v<U, Dual<T, N>>, int> = 0>         \
  Dual<T, N> NAME(const U& a, const Dual<T, N>& b) {                                   \
    return NAME(Dual<T, N>(a), b);                                                     \
  }
BACKSTEP_DUAL_MIXED_BINARY(pow)
BACKSTEP_DUAL_MIXED_BINARY(atan2)
BACKSTEP_DUAL_MIXED_BINARY(hypot)
BACKSTEP_DUAL_MIXED_BINARY(copysign)
BACKSTEP_DUAL_MIXED_BINARY(fmin)
BACKSTEP_DUAL_MIXED_BINARY(fmax)
#undef BACKSTEP_DUAL_MIXED_BINARY

/// Whether the value and every derivative (every layer) are finite: Ceres' convention, so a finite
/// value with a NaN or infinite derivative is not finite.
template <class T, int N>
bool isfinite(const Dual<T, N>& a) {
  using std::isfinite;
  if (!isfinite(a.v)) return false;
  bool finite = true;
  detail::for_each_direction<Dual<T, N>>(a.held_directions(),
                                         [&](int k) { finite = finite && isfinite(a.d[k]); });
  return finite;
}

namespace detail {
// Whether x is zero in every layer (every held d_k too, recursively).
template <class T>
bool is_zero_everywhere(const T& x) {
  if constexpr (is_dual<T>::value) {
    if (!is_zero_everywhere(x.v)) return false;
    bool zero = true;
    for_each_direction<T>(x.held_directions(), [&](int k) { zero = zero && is_zero_everywhere(x.d[k]); });
    return zero;
  } else {
    return x == T(0);
  }
}
// Whether x carries no derivative in any layer.
template <class T, int N>
bool is_constant(const Dual<T, N>& x) {
  if constexpr (is_dual<T>::value) {
    if (!is_constant(x.v)) return false;
  }
  bool constant = true;
  for_each_direction<Dual<T, N>>(x.held_directions(),
                                 [&](int k) { constant = constant && is_zero_everywhere(x.d[k]); });
  return constant;
}
}  // namespace detail

/// The square of x (cheaper and clearer than pow(x, 2)).
template <class S>
constexpr S square(const S& x) {
  return x * x;
}

}  // namespace backstep

// ---- Eigen ----------------------------------------------------------------------------------
// Duals as Eigen scalars, and mixed expressions with their scalar T and with double
// (Matrix<Dual> * Vector2d, 2.0 * Matrix<Dual>) that evaluate through the mixed operators above.
// A matrix-vector product Matrix<Dual> * Vector<double> of dynamic or large fixed size (n ≥ 8)
// goes through Eigen's GEMV kernel, which hands it the product's scalar factor as the double
// operand's type (get_factor below): that factor must then be a constant, and a product scaled by
// a Dual with derivatives ((s * A) * x) throws std::logic_error rather than drop them. Mixed
// matrix-matrix products of that size do not compile: cast the double operand (.cast<Dual>()).
namespace Eigen {
template <class T, int N>
struct NumTraits<backstep::Dual<T, N>> : GenericNumTraits<backstep::Dual<T, N>> {
  using Real = backstep::Dual<T, N>;
  using NonInteger = Real;
  using Nested = Real;
  using Literal = Real;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = (N + 1) * NumTraits<T>::ReadCost,
    AddCost = (N + 1) * NumTraits<T>::AddCost,
    MulCost = (2 * N + 1) * NumTraits<T>::MulCost + N * NumTraits<T>::AddCost
  };
  static Real epsilon() { return Real(NumTraits<double>::epsilon()); }
  static Real dummy_precision() { return Real(NumTraits<double>::dummy_precision()); }
  static Real highest() { return Real(NumTraits<double>::highest()); }
  static Real lowest() { return Real(NumTraits<double>::lowest()); }
  static Real infinity() { return Real(NumTraits<double>::infinity()); }
  static Real quiet_NaN() { return Real(NumTraits<double>::quiet_NaN()); }
  static int digits10() { return NumTraits<double>::digits10(); }
  static int digits() { return NumTraits<double>::digits(); }
};

template <class T, int N, class BinaryOp>
struct ScalarBinaryOpTraits<backstep::Dual<T, N>, T, BinaryOp> {
  using ReturnType = backstep::Dual<T, N>;
};
template <class T, int N, class BinaryOp>
struct ScalarBinaryOpTraits<T, backstep::Dual<T, N>, BinaryOp> {
  using ReturnType = backstep::Dual<T, N>;
};
// Nested duals with double (for Dual<double, N>, double is T above).
template <class T, int M, int N, class BinaryOp>
struct ScalarBinaryOpTraits<backstep::Dual<backstep::Dual<T, M>, N>, double, BinaryOp> {
  using ReturnType = backstep::Dual<backstep::Dual<T, M>, N>;
};
template <class T, int M, int N, class BinaryOp>
struct ScalarBinaryOpTraits<double, backstep::Dual<backstep::Dual<T, M>, N>, BinaryOp> {
  using ReturnType = backstep::Dual<backstep::Dual<T, M>, N>;
};
namespace internal {
// The scalar factor of a mixed GEMV (see above), converted to the double operand's type.
template <class T, int N>
struct get_factor<backstep::Dual<T, N>, double> {
  static double run(const backstep::Dual<T, N>& factor) {
    if (!backstep::detail::is_constant(factor))
      throw std::logic_error(
          "backstep::Dual: a mixed Dual-double matrix-vector product scaled by a Dual with derivatives; "
          "cast the double operand (.cast<Dual>()) or apply the factor outside the product");
    return backstep::value_of(factor);
  }
};
}  // namespace internal
}  // namespace Eigen
