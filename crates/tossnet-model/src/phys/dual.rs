//! Forward-mode dual numbers: a value and its derivatives with respect to `N` inputs.
//!
//! The physical decoder ([`super::flight`]) is written once over [`Scalar`]; run on `f64` it is
//! the prediction, run on `Dual<N>` it also gives the Jacobian of every output with respect to
//! the decoder's `N` parameters, which is what the autodiff operation's backward pass contracts
//! with the incoming gradient. Forward mode fits: 16 inputs, 360 outputs per toss.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What the decoder needs of a number.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant.
    fn c(x: f64) -> Self;
    /// The value (derivatives dropped).
    fn re(&self) -> f64;
    /// Square root (of a positive number).
    fn sqrt(self) -> Self;
    /// Exponential.
    fn exp(self) -> Self;
    /// atan2(self, x), the angle of (x, self).
    fn atan2(self, x: Self) -> Self;
    /// Product with a constant (cheaper than `c(k) * self` for duals).
    fn scale(self, k: f64) -> Self;
}

impl Scalar for f64 {
    fn c(x: f64) -> Self {
        x
    }
    fn re(&self) -> f64 {
        *self
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    fn scale(self, k: f64) -> Self {
        self * k
    }
}

/// A value and its gradient with respect to `N` inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    /// Value.
    pub re: f64,
    /// ∂value/∂input_k.
    pub eps: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// Input `k` with value `x` (derivative 1 with respect to itself).
    pub fn var(x: f64, k: usize) -> Self {
        let mut eps = [0.0; N];
        eps[k] = 1.0;
        Self { re: x, eps }
    }
    /// f(self) with f(re) = `v` and f′(re) = `d`.
    #[inline(always)]
    fn chain(self, v: f64, d: f64) -> Self {
        let mut eps = self.eps;
        for e in &mut eps {
            *e *= d;
        }
        Self { re: v, eps }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for (a, b) in self.eps.iter_mut().zip(o.eps) {
            *a += b;
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for (a, b) in self.eps.iter_mut().zip(o.eps) {
            *a -= b;
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    // The product rule: d(ab) = a db + b da.
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn mul(self, o: Self) -> Self {
        Self {
            re: self.re * o.re,
            eps: std::array::from_fn(|k| self.eps[k] * o.re + self.re * o.eps[k]),
        }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        Self {
            re: q,
            eps: std::array::from_fn(|k| (self.eps[k] - q * o.eps[k]) * inv),
        }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.scale(-1.0)
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn c(x: f64) -> Self {
        Self {
            re: x,
            eps: [0.0; N],
        }
    }
    fn re(&self) -> f64 {
        self.re
    }
    fn sqrt(self) -> Self {
        let v = self.re.sqrt();
        self.chain(v, 0.5 / v)
    }
    fn exp(self) -> Self {
        let v = self.re.exp();
        self.chain(v, v)
    }
    fn atan2(self, x: Self) -> Self {
        // d atan2(y, x) = (x dy − y dx) / (x² + y²)
        let (y, r2) = (self.re, self.re * self.re + x.re * x.re);
        Self {
            re: y.atan2(x.re),
            eps: std::array::from_fn(|k| (x.re * self.eps[k] - y * x.eps[k]) / r2),
        }
    }
    #[inline(always)]
    fn scale(self, k: f64) -> Self {
        self.chain(self.re * k, k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of a scalar function of two inputs.
    fn fd(f: impl Fn(f64, f64) -> f64, x: f64, y: f64) -> [f64; 2] {
        let h = 1e-6;
        [
            (f(x + h, y) - f(x - h, y)) / (2.0 * h),
            (f(x, y + h) - f(x, y - h)) / (2.0 * h),
        ]
    }

    fn generic<T: Scalar>(x: T, y: T) -> T {
        (x * x + y * y + x.exp() / (y * y + T::c(1.0))).sqrt() - y.atan2(x).scale(3.0)
            + (-x) * T::c(0.5)
    }

    #[test]
    fn dual_derivatives_match_finite_differences() {
        for (x, y) in [(0.7, 1.3), (-0.4, 2.0), (1.5, -0.2)] {
            let d = generic(Dual::<2>::var(x, 0), Dual::<2>::var(y, 1));
            assert!((d.re - generic(x, y)).abs() < 1e-15);
            let want = fd(generic::<f64>, x, y);
            for (k, (got, want)) in d.eps.iter().zip(want).enumerate() {
                assert!(
                    (got - want).abs() < 1e-7,
                    "∂/∂{k} at ({x}, {y}): {got} vs {want}"
                );
            }
        }
    }
}
