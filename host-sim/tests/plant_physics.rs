//! The simulated arm plant against physics written out by hand, not against firmware-core.
//!
//! The plant integrates its arm dynamics with firmware-core's own `Arm` (D, C, g), which the
//! controllers also use: a closed-loop test cannot see an error the two share. Here the plant's
//! trajectory is checked against the energy balance of the physical arm, with the kinetic and
//! potential energy computed in this file from the masses, lengths, centres of mass and link
//! inertias (the velocities of the centres of mass by hand, not `Arm::kinetic_energy` or
//! `Arm::potential_energy`):
//!
//! * bridges off (`u = None`), no friction: no current flows, so `T + V` is conserved;
//! * bridges shorted (`u = 0 V`): the motors are generators loaded by their own resistance, and
//!   `T + V + ½ L i²` falls by exactly `∫ (R i² + N² bm w²) dt`.
//!
//! Rotor: the plant adds the reflected rotor inertia `N² Jm` to the diagonal of D (each rotor
//! turns at `N q̇_j`, relative to the link that carries its stator), so its kinetic energy is
//! `½ Jm (N q̇_j)²` per joint, added here to the links'.

use firmware_core::arm::{Arm, PhysicalParams};
use firmware_core::motor::MotorParams;
use host_sim::plant::{ArmPlant, JointPlant};

/// 50 µs tick (the runner's), one RK4 step per tick (no friction, so no bristle substeps).
const H: f64 = 50e-6;
const BUS: f64 = 48.0;

/// A 1 m / 1 m arm, 8 kg and 4 kg, centres of mass at mid-link, `m l² / 12` link inertias
/// (0.67 and 0.33 kg m²), g = 9.81.
const ARM: PhysicalParams<f64> = PhysicalParams {
    mass: [8.0, 4.0],
    length: [1.0, 1.0],
    com: [0.5, 0.5],
    inertia: [0.67, 0.33],
    gravity: 9.81,
};

fn motor(viscous_friction: f32) -> MotorParams {
    MotorParams {
        viscous_friction,
        ..MotorParams::SPEC_DEFAULT
    }
}

fn plant(m: &MotorParams, q: [f64; 2], w: [f64; 2]) -> ArmPlant {
    let arm = Arm::from_physical(&ARM).unwrap();
    let joint = JointPlant {
        motor: *m,
        friction: None,
        cogging: None,
        thermal: None,
        hard_stop: None,
        compliance: None,
    };
    let mut p = ArmPlant::new(&arm, &[joint, joint], H, 1).unwrap();
    p.set_state(q, w);
    p
}

/// Mechanical energy `T + V` of the physical arm and its two rotors, J, by hand. `x` horizontal,
/// `y` up, joint 1 at the origin, `q = 0` hanging straight down:
///
/// ```text
/// r_c1 = lc1 (sin q1, -cos q1)
/// r_c2 = l1 (sin q1, -cos q1) + lc2 (sin(q1 + q2), -cos(q1 + q2))
/// ```
///
/// and their time derivatives; link angular speeds `q̇1` and `q̇1 + q̇2`.
fn mechanical_energy(m: &MotorParams, q: [f64; 2], w: [f64; 2]) -> f64 {
    let PhysicalParams {
        mass: [m1, m2],
        length: [l1, _],
        com: [lc1, lc2],
        inertia: [i1, i2],
        gravity: g,
    } = ARM;
    let (q12, w12) = (q[0] + q[1], w[0] + w[1]);
    let (s1, c1, s12, c12) = (q[0].sin(), q[0].cos(), q12.sin(), q12.cos());
    // velocities of the centres of mass, d/dt of the positions above
    let v1 = [lc1 * c1 * w[0], lc1 * s1 * w[0]];
    let v2 = [
        l1 * c1 * w[0] + lc2 * c12 * w12,
        l1 * s1 * w[0] + lc2 * s12 * w12,
    ];
    let sq = |v: [f64; 2]| v[0] * v[0] + v[1] * v[1];
    let links =
        0.5 * m1 * sq(v1) + 0.5 * i1 * w[0] * w[0] + 0.5 * m2 * sq(v2) + 0.5 * i2 * w12 * w12;
    let (n, jm) = (f64::from(m.gear_ratio), f64::from(m.rotor_inertia));
    let rotors = 0.5 * jm * ((n * w[0]).powi(2) + (n * w[1]).powi(2));
    // heights of the centres of mass: y_c1 = -lc1 cos q1, y_c2 = -l1 cos q1 - lc2 cos(q1 + q2)
    let potential = m1 * g * (-lc1 * c1) + m2 * g * (-l1 * c1 - lc2 * c12);
    links + rotors + potential
}

fn state(p: &ArmPlant) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let j = p.joints();
    ([j[0].q, j[1].q], [j[0].w, j[1].w], [j[0].i, j[1].i])
}

/// Bridges off from a swinging start: 2 s (40 000 ticks), the elbow going round through large
/// angles (it turns through 7 rad), so that gravity and the centrifugal and Coriolis terms all
/// exchange energy (the potential energy swings by 42 J, the link kinetic energy by 56 J).
///
/// One effect is the plant's model of a switched-off bridge, not of the arm: it holds the
/// armature voltage at the back-EMF `Ke N w0` of the tick's start, so that `i` is 0 at the ends
/// of each tick, but within a tick `L di/dt = Ke N (w0 - w) ≈ -Ke N α t` (α = dw/dt) lets
/// `i = -Ke N α t² / (2 L)` flow. Its work on joint `j` over a tick is
/// `∫ N Kt i w dt ≈ -(N Kt)(Ke N) α w0 h³ / (6 L)`, which sums over the ticks to
/// `-c Δ(½ w_j²)` with `c = (N Kt)(Ke N) h² / (6 L) = 9.33e-6 kg m²` at h = 50 µs: an apparent
/// extra inertia, 2.5e-5 of the rotor's 0.366 kg m², and no drift. Measured: `E - E0` is
/// `-9.30e-6 Δ(½ Σ w²)` throughout (up to -5.3e-4 J), scaling as h² (2.1e-3, 5.3e-4, 1.3e-4,
/// 3.4e-5 J at h = 100, 50, 25, 12.5 µs). The test takes that term out and bounds the rest.
///
/// What is left: the neglected `R i` in the current (a relative `R h / (4 L) = 0.5 %` of the
/// term, up to 3e-6 J here), RK4 at `dt = 50 µs` on motions of a few rad/s (local error of order
/// `(ω dt)^5 E`, under 1e-15 J per step) and f64 rounding (~1e-16 E per step). Bound: 1e-5 J,
/// five times the first (measured 2.1e-6 J). A sign error in the Coriolis term puts
/// `2 q̇ᵀ C q̇` (several W at these speeds) into the arm: tried, it gives 94 J.
#[test]
fn with_the_bridges_off_the_mechanical_energy_is_conserved() {
    let m = motor(0.0);
    let (q0, w0) = ([1.2, -0.8], [0.5, 2.5]);
    let mut p = plant(&m, q0, w0);
    let e0 = mechanical_energy(&m, q0, w0);
    let kt_n = f64::from(m.torque_constant * m.gear_ratio);
    let ke_n = f64::from(m.back_emf_constant * m.gear_ratio);
    let c = kt_n * ke_n * H * H / (6.0 * f64::from(m.inductance));
    let half_w2 = |w: [f64; 2]| 0.5 * (w[0] * w[0] + w[1] * w[1]);
    let (mut worst, mut raw) = (0.0f64, 0.0f64);
    let (mut v_min, mut v_max) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut q2_range = (f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..40_000 {
        // a bus the back-EMF never reaches (the arm swings at up to about 9 rad/s, 50 V):
        // the body diodes never conduct and no current flows
        p.step([None, None], 1000.0);
        let (q, w, i) = state(&p);
        assert!(i == [0.0, 0.0], "current with the bridges off: {i:?}");
        let de = mechanical_energy(&m, q, w) - e0;
        raw = raw.max(de.abs());
        worst = worst.max((de + c * (half_w2(w) - half_w2(w0))).abs());
        let v = mechanical_energy(&m, q, [0.0, 0.0]);
        v_min = v_min.min(v);
        v_max = v_max.max(v);
        q2_range = (q2_range.0.min(q[1]), q2_range.1.max(q[1]));
    }
    println!(
        "E0 = {e0} J, potential {v_min}..{v_max} J, elbow {q2_range:?} rad, c = {c:e}, \
         worst |E - E0| = {raw:e} J, after the bridge term {worst:e} J"
    );
    // the run is not trivial: energy moves between T and V, and the elbow swings widely
    assert!(v_max - v_min > 30.0, "potential {v_min}..{v_max}");
    assert!(q2_range.1 - q2_range.0 > 5.0, "elbow {q2_range:?}");
    // without the correction the bridge term alone stays below 1e-3 J
    assert!(raw < 1e-3, "|E - E0| up to {raw:e} J");
    assert!(worst < 1e-5, "|E - E0 + c Δ(½ w²)| up to {worst:e} J");
}

/// Bridges shorted (`u = 0 V`) from the same start, with bearing friction
/// `bm = 1e-5 N m s/rad` (0.1 N m s/rad at the joint): the back-EMF drives `i` through `R`, the
/// motor torque `N Kt i` brakes the arm, and with `Kt = Ke` the power balance is
///
/// ```text
/// d/dt (T + V + ½ L Σ i²) = -Σ (R i² + N² bm w²)
/// ```
///
/// `∫ (R i² + N² bm w²) dt` is integrated in this test by Simpson's rule over the 50 µs ticks:
/// the fastest time scale is `L/R = 2.3 ms` (46 ticks), so its relative error is of order
/// `(h/τ)^4/180 ~ 1e-9`. Measured over 1 s: of its 61.7 J above the rest position the arm
/// loses 51.1 J, 51.0 J into the windings and 0.098 J into the bearings, and the balance closes
/// to 3.9e-8 J at every tick. Bound 1e-5 J (2e-7 of the energy lost, 1e-4 of the bearing
/// term): a plant that dropped the back-EMF, the bearing friction or the reflected rotor
/// inertia would miss by joules; with the sign of the Coriolis term flipped in firmware-core
/// (tried, not committed) this balance misses by 0.21 J and the bridges-off one by 94 J.
#[test]
fn with_the_bridges_shorted_the_energy_lost_is_the_winding_and_bearing_heat() {
    let m = motor(1e-5);
    let (q0, w0) = ([1.2, -0.8], [0.5, 2.5]);
    let mut p = plant(&m, q0, w0);
    let (r, l, n) = (
        f64::from(m.resistance),
        f64::from(m.inductance),
        f64::from(m.gear_ratio),
    );
    let n2bm = n * n * f64::from(m.viscous_friction);
    // (winding heat, bearing heat) per second, W
    let loss_rate = |w: [f64; 2], i: [f64; 2]| {
        [
            r * (i[0] * i[0] + i[1] * i[1]),
            n2bm * (w[0] * w[0] + w[1] * w[1]),
        ]
    };
    let total = |q: [f64; 2], w: [f64; 2], i: [f64; 2]| {
        mechanical_energy(&m, q, w) + 0.5 * l * (i[0] * i[0] + i[1] * i[1])
    };
    let e0 = total(q0, w0, [0.0, 0.0]);
    let rest = mechanical_energy(&m, [0.0, 0.0], [0.0, 0.0]);
    // Simpson over pairs of ticks: (h/3) (f0 + 4 f1 + f2)
    let mut f_prev = loss_rate(w0, [0.0, 0.0]);
    let (mut heat, mut worst) = ([0.0f64; 2], 0.0f64);
    for _ in 0..10_000 {
        p.step([Some(0.0), Some(0.0)], BUS);
        let (_, w1, i1) = state(&p);
        let f_mid = loss_rate(w1, i1);
        p.step([Some(0.0), Some(0.0)], BUS);
        let (q2, w2, i2) = state(&p);
        let f_end = loss_rate(w2, i2);
        for k in 0..2 {
            heat[k] += H / 3.0 * (f_prev[k] + 4.0 * f_mid[k] + f_end[k]);
        }
        f_prev = f_end;
        worst = worst.max((total(q2, w2, i2) + heat[0] + heat[1] - e0).abs());
    }
    let (q, w, i) = state(&p);
    let e = total(q, w, i);
    println!(
        "E0 - rest = {} J, E - rest = {} J, heat in the windings {} J, in the bearings {} J, worst balance {worst:e} J",
        e0 - rest,
        e - rest,
        heat[0],
        heat[1]
    );
    // the shorted motors brake hard: most of the energy above rest is gone
    assert!(e - rest < 0.2 * (e0 - rest), "{e} vs {e0} (rest {rest})");
    assert!(worst < 1e-5, "energy balance off by {worst:e} J");
}
