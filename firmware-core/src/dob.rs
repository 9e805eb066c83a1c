//! A disturbance observer (DOB) on the velocity loop (or on a current-mode axis' command,
//! [`crate::cascade`]): the torque the loop's model does not explain, estimated from the torque it commands and the speed it measures, low-passed by a
//! first-order `Q(s) = g / (s + g)`, and fed forward so that the PI only sees what the
//! estimate misses.
//!
//! The velocity loop's plant, with the model feedforward `τ_ff` (e.g. computed torque) doing
//! its part, is `J_n (ω - ω_d)' = τ_fb - τ_d`: `τ_fb` the torque beyond the feedforward (the
//! PI's output plus this observer's own compensation), `ω_d` the speed the feedforward is
//! for (the velocity feedforward), `τ_d` friction and whatever else the model misses. The
//! estimate is
//!
//! ```text
//! τ̂_d = Q(s) [τ_fb - J_n s e],   e = ω - ω_d
//! ```
//!
//! discretised for a torque held over the update period `Δ` (the drive's zero-order hold):
//! over one period the speed error moves by exactly `Δ (τ_fb - τ_d) / J_n`, so
//!
//! ```text
//! x_k = τ_fb,k-1 - J_n (e_k - e_k-1) / Δ        (= τ_d over the last period, exactly)
//! y_k = y_k-1 + α (x_k - y_k-1),   α = 1 - e^{-g Δ}
//! ```
//!
//! and a load step `d` is estimated as `d (1 - (1 - α)^k)` after `k` updates, without bias.
//! The first update has no previous speed and takes `x = τ_fb`. The output is limited to
//! `±limit` (and the state with it). Against the LuGre
//! observer ([`crate::friction`]) it needs no friction model, only the inertia, and it also
//! takes out a load or a model error; its bandwidth `g` bounds how fast a disturbance is
//! rejected, and the noise of `J_n g e` grows with it.
//!
//! ```
//! use firmware_core::dob::{DisturbanceObserver, DobConfig, DobState};
//! let cfg = DobConfig { inertia: 2.0, bandwidth: 100.0, limit: 50.0 };
//! let dob = DisturbanceObserver::new(&cfg, 200e-6).unwrap();
//! // a pure inertia J = 2 kg m^2 under a 3 N m load, the command 0: the speed falls at 1.5 rad/s^2
//! let (mut s, mut w, mut est) = (DobState::default(), 0.0f32, 0.0);
//! for _ in 0..2500 {
//!     est = dob.update(&mut s, 0.0, w); // 0.5 s = 50 / g
//!     w -= 200e-6 * 3.0 / 2.0;
//! }
//! assert!((est - 3.0).abs() < 0.01);
//! ```

use crate::error::{ConfigError, check};
use crate::math::{clamp, one_minus_exp_neg};

/// Disturbance-observer configuration. Validated by [`DisturbanceObserver::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DobConfig {
    /// Nominal inertia `J_n` at the joint, kg m^2, `> 0` (the velocity loop's).
    pub inertia: f32,
    /// Bandwidth `g` of the Q filter, rad/s, `> 0` and at most `0.5 / Δ`.
    pub bandwidth: f32,
    /// Largest `|τ̂_d|`, N m, `>= 0`.
    pub limit: f32,
}

/// The validated observer for one update period.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DisturbanceObserver {
    /// `J_n / Δ`, N m s^2/rad.
    j_over_h: f32,
    /// `1 - e^{-g Δ}`.
    alpha: f32,
    limit: f32,
}

/// The observer's state: the Q filter's output, N m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DobState {
    y: f32,
    /// The previous update's speed error, rad/s.
    previous: Option<f32>,
}

impl DobState {
    /// Back to rest.
    pub const fn reset(&mut self) {
        self.y = 0.0;
        self.previous = None;
    }
}

impl DisturbanceObserver {
    /// Validate `cfg` for update period `period` (s); an error names the field.
    ///
    /// ```
    /// use firmware_core::dob::{DisturbanceObserver, DobConfig};
    /// let cfg = DobConfig { inertia: 1.0, bandwidth: 3000.0, limit: 10.0 };
    /// let e = DisturbanceObserver::new(&cfg, 200e-6).unwrap_err();
    /// assert_eq!(e.field, "bandwidth"); // above 0.5 / 200 µs = 2500 rad/s
    /// ```
    pub fn new(cfg: &DobConfig, period: f32) -> Result<Self, ConfigError> {
        let h = check::positive(period, "period")?;
        let j = check::positive(cfg.inertia, "inertia")?;
        let g = Self::check_bandwidth(cfg.bandwidth, h)?;
        let limit = check::non_negative(cfg.limit, "limit")?;
        let j_over_h = j / h;
        check::require(j_over_h.is_finite(), "inertia")?;
        Ok(Self {
            j_over_h,
            alpha: one_minus_exp_neg(g * h),
            limit,
        })
    }

    /// The largest bandwidth `g` for update period `period` (s): `0.5 / period`, rad/s.
    pub fn max_bandwidth(period: f32) -> f32 {
        0.5 / period
    }

    /// `bandwidth` (rad/s) checked for update period `period` (s): finite, `> 0` and
    /// `g Δ <= 0.5` ([`DisturbanceObserver::max_bandwidth`]); the one home of the limit, which
    /// [`DisturbanceObserver::new`] and a configuration's own validation call. An error names
    /// `bandwidth` (or `period`).
    ///
    /// ```
    /// use firmware_core::dob::DisturbanceObserver;
    /// assert!(DisturbanceObserver::check_bandwidth(2500.0, 200e-6).is_ok());
    /// assert_eq!(DisturbanceObserver::check_bandwidth(2501.0, 200e-6).unwrap_err().field, "bandwidth");
    /// ```
    pub fn check_bandwidth(bandwidth: f32, period: f32) -> Result<f32, ConfigError> {
        let h = check::positive(period, "period")?;
        let g = check::positive(bandwidth, "bandwidth")?;
        check::require(g * h <= 0.5, "bandwidth")?;
        Ok(g)
    }

    /// One update: `τ̂_d = y <- y + α (τ_fb - J_n (e - e_prev)/Δ - y)`, limited to `±limit`,
    /// from the torque beyond the feedforward commanded over the last period `tau_fb` (N m)
    /// and this update's speed error `e = ω - ω_d` (rad/s). O(1), no panic; a non-finite
    /// input resets the state and gives 0.
    #[inline]
    pub fn update(&self, s: &mut DobState, tau_fb: f32, e: f32) -> f32 {
        let de = s.previous.map_or(0.0, |p| e - p);
        let x = tau_fb - self.j_over_h * de;
        let y = s.y + self.alpha * (x - s.y);
        if !y.is_finite() || !e.is_finite() {
            s.reset();
            return 0.0;
        }
        s.y = clamp(y, -self.limit, self.limit);
        s.previous = Some(e);
        s.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const H: f32 = 200e-6;

    /// A pure inertia under a load step, the observer fed the exact speed: with `J_n = J` the
    /// estimate is the load through the discrete `Q`, `d (1 - (1 - α)^(k-1))` after `k`
    /// updates (plus the first update's `α τ_fb`, decaying), within 1e-4 of `d`; and within 2 % of
    /// `d (1 - e^{-g (t - Δ)})`, the continuous `Q`'s a period late.
    #[test]
    fn the_estimate_follows_a_load_step_through_q() {
        let (j, g, d) = (0.8f32, 200.0f32, 5.0f32);
        let dob = DisturbanceObserver::new(
            &DobConfig {
                inertia: j,
                bandwidth: g,
                limit: 100.0,
            },
            H,
        )
        .unwrap();
        let (mut s, mut w) = (DobState::default(), 0.0f32);
        let tau = 1.0; // a constant command as well: only the load is unexplained
        for k in 1..=(3.0 / (g * H)) as usize {
            let est = dob.update(&mut s, tau, w);
            w += H * (tau - d) / j;
            let t = k as f32 * H;
            let alpha = 1.0 - (-g * H).exp();
            // the first update has no speed difference and takes x = tau: y_1 = α tau
            let decay = (1.0 - alpha).powi(k as i32 - 1);
            let exact = d * (1.0 - decay) + alpha * tau * decay;
            assert!(
                (est - exact).abs() < 1e-4 * d,
                "k = {k}: {est} against {exact}"
            );
            let continuous = d * (1.0 - (-g * (t - H)).exp());
            assert!(
                (est - continuous).abs() < 0.02 * d,
                "t = {t}: {est} against {continuous}"
            );
        }
    }

    #[test]
    fn invalid_configurations_name_their_field() {
        let ok = DobConfig {
            inertia: 1.0,
            bandwidth: 100.0,
            limit: 10.0,
        };
        let e = |c: DobConfig| DisturbanceObserver::new(&c, H).unwrap_err().field;
        assert_eq!(e(DobConfig { inertia: 0.0, ..ok }), "inertia");
        assert_eq!(
            e(DobConfig {
                bandwidth: f32::NAN,
                ..ok
            }),
            "bandwidth"
        );
        assert_eq!(e(DobConfig { limit: -1.0, ..ok }), "limit");
        assert_eq!(
            DisturbanceObserver::new(&ok, 0.0).unwrap_err().field,
            "period"
        );
    }

    proptest! {
        /// Any input, NaN and infinities included: no panic, the output within its limit,
        /// a non-finite input gives 0.
        #[test]
        fn no_input_panics_or_leaves_the_limit(
            j in 1e-3f32..100.0, g in 1.0f32..2500.0, limit in 0.0f32..100.0,
            xs in proptest::collection::vec((prop_oneof![4 => -1e4f32..1e4, 1 => Just(f32::NAN),
                1 => Just(f32::INFINITY)], -1e3f32..1e3), 1..200),
        ) {
            let dob = DisturbanceObserver::new(&DobConfig { inertia: j, bandwidth: g, limit }, H).unwrap();
            let mut s = DobState::default();
            for (tau, e) in xs {
                let d = dob.update(&mut s, tau, e);
                prop_assert!(d.is_finite() && d.abs() <= limit);
                if !tau.is_finite() {
                    prop_assert_eq!(d, 0.0);
                }
            }
        }
    }
}
