//! `servo-sim frequency-response`: a chirp through one joint's drive
//! ([`crate::frequency_response`]: the velocity loop's open loop `L` and the plant `G` as the
//! drive measures them), its figures printed (crossover, resonance and the two-mass model's
//! frequency for a compliant joint), and DIR/frequency_response.csv (frequency, magnitude and
//! phase of both), DIR/frequency_response.json and DIR/frequency_response.png.

use std::path::PathBuf;

use firmware_core::joint::Joint;

use super::Failure;
use super::common::{print_written, write_csv, write_json};
use crate::frequency_response::{self as frf, Chirp, Response, db};
use crate::report::Staging;
use crate::scenario::Scenario;

/// Arguments of `servo-sim frequency-response`.
#[derive(clap::Args, Clone)]
pub struct FrequencyResponseArgs {
    /// Scenario file (TOML), e.g. scenarios/compliant.toml.
    scenario: PathBuf,
    /// Joint index (0: shoulder, 1: elbow).
    #[arg(long, default_value_t = 1)]
    joint: usize,
    /// Start frequency of the sweep, Hz.
    #[arg(long, default_value_t = Chirp::elbow().from, allow_negative_numbers = true)]
    from: f64,
    /// End frequency of the sweep, Hz.
    #[arg(long, default_value_t = Chirp::elbow().to, allow_negative_numbers = true)]
    to: f64,
    /// Sweep time, s.
    #[arg(long, default_value_t = Chirp::elbow().duration, allow_negative_numbers = true)]
    duration: f64,
    /// Chirp amplitude on the current reference, A.
    #[arg(long, default_value_t = Chirp::elbow().amplitude, allow_negative_numbers = true)]
    amplitude: f64,
    /// Analysis frequencies, log-spaced over [1.2 from, to / 1.2].
    #[arg(long, default_value_t = Chirp::elbow().points)]
    points: usize,
    /// Output directory (frequency_response.csv, .json, .png).
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

/// The largest sweep, s (the record is kept whole: 60 s at 20 kHz is 1.2 M samples a signal).
const MAX_DURATION: f64 = 60.0;
/// The most analysis frequencies (each is a 17-line DFT over the record).
const MAX_POINTS: usize = 2000;

/// The chirp `a` asks for on `sc`, every flag checked: the sweep below half the tick rate,
/// the amplitude within the current limit.
fn chirp(a: &FrequencyResponseArgs, sc: &Scenario) -> Result<Chirp, String> {
    let Some(joint) = Joint::from_index(a.joint) else {
        return Err(format!("--joint {}: must be 0 or 1", a.joint));
    };
    let nyquist = 0.5 / sc.simulation.tick;
    if !(a.from.is_finite() && a.from > 0.0) {
        return Err(format!("--from {}: must be finite and > 0 Hz", a.from));
    }
    if !(a.to.is_finite() && a.to > 1.44 * a.from && a.to <= nyquist) {
        return Err(format!(
            "--to {}: must exceed 1.44 --from = {} Hz (the analysis band is [1.2 from, to / \
             1.2]) and be at most half the tick rate, {nyquist} Hz (simulation.tick = {})",
            a.to,
            1.44 * a.from,
            sc.simulation.tick
        ));
    }
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= MAX_DURATION) {
        return Err(format!(
            "--duration {}: must be in (0, {MAX_DURATION}] s",
            a.duration
        ));
    }
    let limit = sc.motor.current_limit.get(joint);
    if !(a.amplitude.is_finite() && a.amplitude > 0.0 && a.amplitude <= limit) {
        return Err(format!(
            "--amplitude {}: must be in (0, {limit}] A (motor.current_limit, {joint})",
            a.amplitude
        ));
    }
    if !(2..=MAX_POINTS).contains(&a.points) {
        return Err(format!(
            "--points {}: must be in [2, {MAX_POINTS}]",
            a.points
        ));
    }
    Ok(Chirp {
        joint,
        from: a.from,
        to: a.to,
        duration: a.duration,
        amplitude: a.amplitude,
        points: a.points,
        ..Chirp::elbow()
    })
}

/// `(magnitude dB, phase deg)` of `z`.
fn polar(z: (f64, f64)) -> (f64, f64) {
    (db(z), z.1.atan2(z.0).to_degrees())
}

/// Run `servo-sim frequency-response`; returns the measured response. A refused input or a
/// failed measurement writes nothing.
pub fn frequency_response(a: &FrequencyResponseArgs) -> Result<Response, Failure> {
    let sc = Scenario::load(&a.scenario)?;
    let chirp = chirp(a, &sc)?;
    let analytic = frf::two_mass_frequency(&sc, chirp.joint)?;
    let mut staging = Staging::new(&a.out)?;
    println!(
        "servo-sim frequency-response: {} joint {}, chirp {} -> {} Hz in {} s at {} A, {} \
         points",
        sc.name, a.joint, chirp.from, chirp.to, chirp.duration, chirp.amplitude, chirp.points
    );
    if sc.control.structure == crate::scenario::Structure::ComputedTorque {
        println!(
            "  note: the scenario runs computed torque, whose drives run in current mode; this \
             measures the joint's own cascade (its velocity loop, as the cascade structure runs \
             it), not the computed-torque loop"
        );
    }
    let r = frf::measure(&sc, &chirp)?;
    crate::interrupt::check().map_err(Failure::Interrupted)?;
    let f = &r.frequency;
    let (lo, hi) = (f[0], f[f.len() - 1]);
    // below a compliant joint's antiresonance the crossover is the loop's bandwidth; above
    // it the resonance is looked for
    let split = analytic.map_or(hi, |fa| 0.75 * fa);
    let crossover = r.crossover(lo, split);
    let resonance = analytic.map(|_| r.resonance_above(split));
    let (peak, peak_at) = r.peak_above(split);
    match crossover {
        Some(c) => println!("  velocity loop crossover: {c:.2} Hz"),
        None => println!("  velocity loop crossover: none in [{lo:.2}, {split:.2}] Hz"),
    }
    if let (Some(fr), Some(fa)) = (resonance, analytic) {
        println!(
            "  resonance (|G| peak): {fr:.2} Hz; two-mass model {fa:.2} Hz ({:+.2} %; the \
             grid's step is {:.2} %)",
            100.0 * (fr / fa - 1.0),
            100.0 * (chirp.grid_step() - 1.0)
        );
        println!("  |L| peak above {split:.2} Hz: {peak:+.2} dB at {peak_at:.2} Hz");
    }
    let rows = f
        .iter()
        .zip(r.open_loop.iter().zip(&r.plant))
        .map(|(f, (l, g))| {
            let ((lm, lp), (gm, gp)) = (polar(*l), polar(*g));
            [*f, lm, lp, gm, gp].map(|x| format!("{x:.6e}")).to_vec()
        });
    write_csv(
        &staging.path("frequency_response.csv"),
        &[
            "frequency_hz",
            "open_loop_db",
            "open_loop_phase_deg",
            "plant_db",
            "plant_phase_deg",
        ],
        rows,
    )?;
    let json = serde_json::json!({
        "scenario": sc.name, "joint": a.joint,
        "chirp": {"from": chirp.from, "to": chirp.to, "duration": chirp.duration,
                  "amplitude": chirp.amplitude, "points": chirp.points,
                  "grid_step": chirp.grid_step()},
        "crossover_hz": crossover,
        "resonance_hz": resonance,
        "two_mass_hz": analytic,
        "open_loop_peak": resonance.map(|_| serde_json::json!({"db": peak, "hz": peak_at})),
    });
    write_json(&mut staging, "frequency_response.json", &json)?;
    frf::plot(&staging.path("frequency_response.png"), &[(&sc.name, &r)])?;
    print_written(&staging.commit()?);
    Ok(r)
}
