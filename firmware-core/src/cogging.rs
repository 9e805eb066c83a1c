//! Anticogging: a current feedforward indexed by the motor's angle within its revolution, and
//! the accumulator a calibration fills it from.
//!
//! A permanent-magnet motor's cogging torque is periodic in the rotor angle `θ_m`. The drive
//! measures it as the current its loops need, bin by bin over one revolution, while the motor
//! turns slowly at constant speed (the loops' current then carries friction, load and
//! cogging; the friction and the slowly varying load are the same in neighbouring bins and
//! come out with the table's mean), and adds it back as current feedforward:
//!
//! ```text
//! x = c N / cpr            (c: encoder count within the revolution, N bins)
//! k = floor(x), f = x - k
//! i_ff(c) = (1 - f) a[k] + f a[(k + 1) mod N]
//! ```
//!
//! linear interpolation between bin centres placed at `k cpr / N`, periodic over the revolution.
//! `N` is a const generic: the table is `N` f32 and O(1) to read.
//!
//! ```
//! use firmware_core::cogging::CoggingTable;
//! // 4 bins over 16384 counts: 0, 1, 0, -1 A at counts 0, 4096, 8192, 12288
//! let t = CoggingTable::new([0.0, 1.0, 0.0, -1.0], 16384).unwrap();
//! assert_eq!(t.current_at(4096), 1.0);
//! assert_eq!(t.current_at(2048), 0.5);
//! // between the last bin and the first, over the revolution's end
//! assert_eq!(t.current_at(14336), -0.5);
//! ```

use crate::error::{ConfigError, check};

/// Largest table entry, A (a calibration that measured more than this is refused: no motor's
/// cogging needs it, a fault or a stall does).
pub const MAX_CURRENT: f32 = 1e3;

/// Most bins a table may have (the calibration's bin arithmetic stays in u64 below it).
pub const MAX_BINS: usize = 65_536;

/// Bins per motor revolution of the tables [`crate::servo::ArmServo`] holds (2 KiB per joint):
/// linear interpolation between them is within `(2π/512)^2 / 8 Σ A_k P_k^2` of a cogging curve
/// `Σ A_k sin(P_k θ_m + φ_k)`, 1.1 % of the amplitude for a 24-period harmonic.
pub const STACK_BINS: usize = 512;

/// The table [`crate::servo::ArmServo`] holds per joint.
pub type StackTable = CoggingTable<STACK_BINS>;

/// A validated cogging table: `N` currents (A) at equally spaced motor angles.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CoggingTable<const N: usize> {
    amps: [f32; N],
    /// `N / cpr`, bins per count.
    bins_per_count: f32,
    counts_per_rev: u32,
}

impl<const N: usize> CoggingTable<N> {
    /// The table `amps` (A, each finite and within `±MAX_CURRENT`) over `counts_per_rev`
    /// encoder counts per motor revolution (`>= N`, so that every bin holds a count; `2 <= N <= MAX_BINS`).
    pub fn new(amps: [f32; N], counts_per_rev: u32) -> Result<Self, ConfigError> {
        check::require((2..=MAX_BINS).contains(&N), "bins")?;
        check::require(counts_per_rev as usize >= N, "counts_per_rev")?;
        for a in amps {
            check::within(a, -MAX_CURRENT, MAX_CURRENT, "amps")?;
        }
        Ok(Self {
            amps,
            bins_per_count: N as f32 / counts_per_rev as f32,
            counts_per_rev,
        })
    }

    /// The feedforward at encoder count `count` within the revolution (taken modulo
    /// `counts_per_rev`), A: the interpolation of the module docs. O(1), any `count`.
    #[inline]
    pub fn current_at(&self, count: u32) -> f32 {
        // checked: counts_per_rev >= 2 by construction, which the compiler does not know
        let c = if count < self.counts_per_rev {
            count
        } else {
            count.checked_rem(self.counts_per_rev).unwrap_or(0)
        };
        let x = c as f32 * self.bins_per_count;
        // x in [0, N): the cast truncates (saturating); rounding of x near N is wrapped below
        let k = x as usize;
        let f = x - k as f32;
        let k = if k < N { k } else { 0 };
        let next = if k + 1 < N { k + 1 } else { 0 };
        match (self.amps.get(k), self.amps.get(next)) {
            (Some(a), Some(b)) => a + f * (b - a),
            _ => 0.0,
        }
    }

    /// The table's currents, A.
    pub const fn amps(&self) -> &[f32; N] {
        &self.amps
    }

    /// Encoder counts per motor revolution the table spans.
    pub const fn counts_per_rev(&self) -> u32 {
        self.counts_per_rev
    }
}

/// Sums the current a calibration measured per bin, and makes the table of their means less
/// the overall mean. Fixed size, O(1) per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CoggingCalibration<const N: usize> {
    sum: [f32; N],
    samples: [u32; N],
    counts_per_rev: u32,
}

impl<const N: usize> CoggingCalibration<N> {
    /// An empty calibration for `counts_per_rev` counts per motor revolution (`>= N`, `2 <= N <= MAX_BINS`).
    pub fn new(counts_per_rev: u32) -> Result<Self, ConfigError> {
        check::require((2..=MAX_BINS).contains(&N), "bins")?;
        check::require(counts_per_rev as usize >= N, "counts_per_rev")?;
        Ok(Self {
            sum: [0.0; N],
            samples: [0; N],
            counts_per_rev,
        })
    }

    /// Take in the current `amps` (A) measured at encoder count `count` within the revolution,
    /// into the nearest bin (a non-finite or out-of-range current is skipped).
    pub fn record(&mut self, count: u32, amps: f32) {
        if !(amps.is_finite() && crate::math::abs(amps) <= MAX_CURRENT) {
            return;
        }
        let k = self.bin(count);
        if let (Some(s), Some(n)) = (self.sum.get_mut(k), self.samples.get_mut(k)) {
            *s += amps;
            *n = n.saturating_add(1);
        }
    }

    /// The bin of encoder count `count`: the nearest bin centre `k cpr / N` to `c = count mod
    /// cpr`, `k = round(c N / cpr) = floor((2 c N + cpr) / (2 cpr))` (wrapped to 0 at `N`), in
    /// integers. `count` and `cpr` are u32, so is `c` (a u32 remainder: one UDIV on a
    /// Cortex-M4). The quotient is taken in u32 where `2 c N + cpr` and `2 cpr` fit, which
    /// covers every table whose `2 cpr N` is below 2^32 (the stack's 512 bins up to
    /// 4.19 million counts per revolution), else in u64 (`c < 2^32`, `N <= 2^16`: no overflow
    /// there); both are the exact integer quotient, so the bin is the same either way.
    fn bin(&self, count: u32) -> usize {
        let cpr = self.counts_per_rev;
        let c = count.checked_rem(cpr).unwrap_or(0);
        // 2 N <= 2^17 (N <= MAX_BINS, validated by `new`)
        let n2 = 2 * N as u32;
        let k = match (
            c.checked_mul(n2).and_then(|x| x.checked_add(cpr)),
            cpr.checked_mul(2),
        ) {
            (Some(num), Some(den)) => num.checked_div(den).unwrap_or(0) as usize,
            _ => {
                let (c, cpr) = (u64::from(c), u64::from(cpr));
                (2 * c * N as u64 + cpr).checked_div(2 * cpr).unwrap_or(0) as usize
            }
        };
        if k < N { k } else { 0 }
    }

    /// Samples per bin.
    pub const fn samples(&self) -> &[u32; N] {
        &self.samples
    }

    /// The table: each bin's mean less the mean of the bins (what the loops needed besides
    /// cogging). `None` while a bin has no sample.
    pub fn table(&self) -> Option<CoggingTable<N>> {
        let mut means = [0.0f32; N];
        for ((m, s), n) in means.iter_mut().zip(self.sum).zip(self.samples) {
            if n == 0 {
                return None;
            }
            *m = s / n as f32;
        }
        let mean = means.iter().sum::<f32>() / N as f32;
        for m in &mut means {
            *m -= mean;
        }
        CoggingTable::new(means, self.counts_per_rev).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-harmonic cogging curve sampled at the bin centres is reproduced between them within
    /// the linear interpolation's error bound `(Δθ)^2 / 8 max|i''|`.
    #[test]
    fn interpolation_error_is_within_the_second_derivative_bound() {
        const N: usize = 256;
        let cpr = 16384u32;
        let curve = |c: f64| {
            let th = core::f64::consts::TAU * c / f64::from(cpr);
            0.8 * (6.0 * th).sin() + 0.3 * (12.0 * th + 0.5).sin()
        };
        let mut amps = [0.0f32; N];
        for (k, a) in amps.iter_mut().enumerate() {
            *a = curve(k as f64 * f64::from(cpr) / N as f64) as f32;
        }
        let t = CoggingTable::new(amps, cpr).unwrap();
        let dth = core::f64::consts::TAU / N as f64;
        let bound = dth * dth / 8.0 * (0.8 * 36.0 + 0.3 * 144.0) + 1e-6;
        let worst = (0..cpr)
            .map(|c| (f64::from(t.current_at(c)) - curve(f64::from(c))).abs())
            .fold(0.0, f64::max);
        assert!(worst < bound, "{worst} > {bound}");
        // and it is a real bound, not a loose one: the error reaches a third of it
        assert!(worst > bound / 3.0, "{worst} << {bound}");
        // counts beyond the revolution wrap
        assert_eq!(t.current_at(cpr + 5), t.current_at(5));
        assert!(t.current_at(u32::MAX).is_finite());
    }

    /// The bin in u32 where it fits and in u64 beyond is the u64 formula's everywhere
    /// (`floor((2 c N + cpr) / (2 cpr))`, `c = count mod cpr`, 0 at N): counts over and around
    /// each revolution, the ties between bins, and revolutions on both sides of the u32 path's
    /// limit `2 c N + cpr < 2^32`.
    #[test]
    fn the_bin_is_the_u64_formula_s() {
        fn reference<const N: usize>(count: u32, cpr: u32) -> usize {
            let (c, cpr) = (u64::from(count) % u64::from(cpr), u64::from(cpr));
            let k = ((2 * c * N as u64 + cpr) / (2 * cpr)) as usize;
            if k < N { k } else { 0 }
        }
        fn check<const N: usize>(cpr: u32) {
            let cal = CoggingCalibration::<N>::new(cpr).unwrap();
            let half = cpr / (2 * N as u32);
            let mut counts = std::vec![
                0,
                1,
                cpr - 1,
                cpr,
                cpr.wrapping_add(1),
                u32::MAX,
                u32::MAX - 1
            ];
            for k in [0u32, 1, N as u32 / 2, N as u32 - 1] {
                let centre = (u64::from(k) * u64::from(cpr) / N as u64) as u32;
                for d in [0, 1, half.saturating_sub(1), half, half + 1] {
                    counts.push(centre.saturating_add(d));
                    counts.push(centre.saturating_sub(d));
                }
            }
            let step = (cpr / 4099).max(1);
            counts.extend((0..cpr).step_by(step as usize).take(5000));
            for c in counts {
                assert_eq!(
                    cal.bin(c),
                    reference::<N>(c, cpr),
                    "count {c}, cpr {cpr}, N {N}"
                );
            }
        }
        for cpr in [
            512, 1000, 4096, 16384, 65535, 4_194_303, 4_194_304, 4_194_305,
        ] {
            check::<512>(cpr);
        }
        for cpr in [1 << 20, 1 << 31, (1 << 31) + 1, u32::MAX - 1, u32::MAX] {
            check::<512>(cpr);
            check::<65_536>(cpr);
            check::<2>(cpr);
        }
        check::<65_536>(65_536);
        check::<3>(7);
        // the stack's table: every count of a revolution
        let cal = CoggingCalibration::<STACK_BINS>::new(16384).unwrap();
        for c in 0..16384 * 2 {
            assert_eq!(cal.bin(c), reference::<STACK_BINS>(c, 16384));
        }
    }

    /// Recording a curve plus a constant (friction, load) gives the curve back, its mean
    /// removed; a bin without a sample gives no table.
    #[test]
    fn calibration_recovers_the_curve_less_its_mean() {
        const N: usize = 64;
        let cpr = 4096u32;
        let mut cal = CoggingCalibration::<N>::new(cpr).unwrap();
        assert!(cal.table().is_none());
        let curve = |c: u32| (core::f32::consts::TAU * 3.0 * c as f32 / cpr as f32).sin();
        for c in 0..cpr {
            cal.record(c, 2.5 + curve(c));
        }
        cal.record(7, f32::NAN);
        let t = cal.table().unwrap();
        // each bin is the mean of the curve over the counts nearest its centre, 64k - 32 ..
        // 64k + 31 (wrapping for bin 0), computed here in f64; the curve's mean over a
        // revolution is 0, so the constant is all the table's mean removes
        let width = cpr / N as u32;
        for k in 0..N {
            let centre = k as i64 * i64::from(width);
            let expect = (centre - i64::from(width / 2)..centre + i64::from(width / 2))
                .map(|c| f64::from(curve(c.rem_euclid(i64::from(cpr)) as u32)))
                .sum::<f64>()
                / f64::from(width);
            let got = f64::from(t.amps()[k]);
            assert!((got - expect).abs() < 1e-4, "bin {k}: {got} vs {expect}");
        }
        assert_eq!(cal.samples().iter().sum::<u32>(), cpr);
    }

    #[test]
    fn validation_names_the_field() {
        assert_eq!(
            CoggingTable::new([0.0; 8], 4).unwrap_err().field,
            "counts_per_rev"
        );
        assert_eq!(
            CoggingTable::new([f32::NAN; 8], 64).unwrap_err().field,
            "amps"
        );
        assert_eq!(CoggingTable::new([0.0; 1], 64).unwrap_err().field, "bins");
        assert_eq!(
            CoggingCalibration::<8>::new(4).unwrap_err().field,
            "counts_per_rev"
        );
    }
}
