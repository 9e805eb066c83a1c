//! `servo-sim compare`: compensation none, static and lugre on the friction plant, plus a
//! friction-free reference, in one table, DIR/summary.json and the path and error plots.

use std::path::PathBuf;

use plotters::style::{BLACK, BLUE, GREEN, MAGENTA, RED};

use super::Failure;
use super::common::{
    comp_name, load_scenario, print_case, print_written, set_name, simulate, table_header,
    write_json, written,
};
use crate::report::{self, Staging};
use crate::scenario::{CompensationKind, FrictionSet, Scenario};

/// Arguments of `servo-sim compare`.
#[derive(clap::Args, Clone)]
pub struct CompareArgs {
    /// Scenario file (TOML); the embedded default (seed-1 circle) if omitted.
    scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

impl Default for CompareArgs {
    /// The embedded default scenario into `./out`, with a progress bar.
    fn default() -> Self {
        Self {
            scenario: None,
            out: PathBuf::from("out"),
            quiet: false,
        }
    }
}

/// The four cases `servo-sim compare` runs of `base`, named: compensation none, static and
/// lugre on the scenario's plant friction (`stiff` if it has none), and the friction-free
/// reference without compensation; each compensation models that plant friction. Not
/// validated here.
pub fn cases(base: &Scenario) -> Vec<(&'static str, Scenario)> {
    let plant = if base.friction.plant == FrictionSet::None {
        FrictionSet::Stiff
    } else {
        base.friction.plant
    };
    let mut cases = Vec::new();
    for (name, comp, fr) in [
        ("none", CompensationKind::None, plant),
        ("static", CompensationKind::Static, plant),
        ("lugre", CompensationKind::Lugre, plant),
        (
            "friction-free reference",
            CompensationKind::None,
            FrictionSet::None,
        ),
    ] {
        let mut sc = base.clone();
        sc.friction.compensation = comp;
        sc.friction.plant = fr;
        sc.friction.model = Some(plant);
        cases.push((name, sc));
    }
    cases
}

/// Run `servo-sim compare`: the four cases simulated, summary.json and the plots written into
/// `--out`, the table printed.
pub fn compare(a: &CompareArgs) -> Result<(), Failure> {
    let base = load_scenario(&a.scenario)?;
    let cases = cases(&base);
    for (_, sc) in &cases {
        sc.validate()?;
    }
    let mut staging = Staging::new(&a.out)?;
    let mut results = Vec::new();
    for (name, sc) in &cases {
        let (rows, m, wall) = simulate(sc, a.quiet, name, None)?;
        results.push((name.to_string(), sc.clone(), rows, m, wall));
    }
    let json_cases: Vec<_> = results
        .iter()
        .map(|(name, sc, _, m, wall)| {
            let mut case = report::case_json(
                name,
                comp_name(sc.friction.compensation),
                set_name(sc.friction.plant),
                m,
                *wall,
            );
            if let Some(d) = &m.diverged {
                case["diverged"] = d.json();
            }
            case
        })
        .collect();
    write_json(
        &mut staging,
        "summary.json",
        &serde_json::json!({"scenario": base.name, "cases": json_cases}),
    )?;
    let diverged: Vec<String> = results
        .iter()
        .filter_map(|(name, _, _, m, _)| m.diverged.map(|d| format!("case {name}: {d}")))
        .collect();
    if !diverged.is_empty() {
        let files = staging.commit()?;
        return Err(Failure::Diverged(format!(
            "{}; {} (no plots)",
            diverged.join("; "),
            written(&files)
        )));
    }
    let colors = [RED, MAGENTA, GREEN, BLACK];
    let mut series = vec![(
        "ideal",
        BLUE,
        results[0]
            .2
            .iter()
            .map(|r| (r.p_d[0], r.p_d[1]))
            .collect::<Vec<_>>(),
    )];
    for ((name, _, rows, _, _), c) in results.iter().zip(colors) {
        series.push((
            name.as_str(),
            c,
            rows.iter().map(|r| (r.p[0], r.p[1])).collect(),
        ));
    }
    report::figure(
        &staging.path("compare.png"),
        (900, 900),
        &[(
            "End-effector paths by compensation",
            "x [m]",
            "y [m]",
            series,
            true,
        )],
    )?;
    let mut errs = Vec::new();
    for ((name, _, rows, _, _), c) in results.iter().zip(colors) {
        errs.push((
            name.as_str(),
            c,
            rows.iter()
                .map(|r| (r.t, 1e3 * ((r.p[0] - r.p_d[0]).hypot(r.p[1] - r.p_d[1]))))
                .collect(),
        ));
    }
    report::figure(
        &staging.path("compare_errors.png"),
        (1000, 500),
        &[("Task-space error", "t [s]", "|p - p_d| [mm]", errs, false)],
    )?;
    let files = staging.commit()?;
    println!(
        "servo-sim compare: {} ({:?}, {} s, plant friction {})",
        base.name,
        base.control.structure,
        base.simulation.duration,
        set_name(cases[0].1.friction.plant)
    );
    table_header();
    for (name, _, _, m, wall) in &results {
        print_case(name, m, *wall);
    }
    print_written(&files);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::Command;
    use super::super::common::testing::{is_png, parse_out, read_json, short_scenario, tmpdir};
    use super::*;

    /// 0.2 s of the default scenario: four cases in summary.json, the friction-free reference
    /// on a frictionless plant, and the uncompensated case well behind the others (the binary
    /// prints 0.140 mm RMS for it against 0.014 for the rest).
    #[test]
    fn compare_writes_four_cases_and_plots() {
        let d = tmpdir("compare");
        let scen = short_scenario(&d, "default.toml", "0.2");
        let (Command::Compare(a), out) =
            parse_out(&d, &["compare", scen.to_str().unwrap(), "--quiet"])
        else {
            panic!("not compare");
        };
        compare(&a).unwrap();
        let v = read_json(&out.join("summary.json"));
        let cases = v["cases"].as_array().unwrap();
        let names: Vec<_> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
        assert_eq!(
            names,
            ["none", "static", "lugre", "friction-free reference"]
        );
        assert_eq!(cases[3]["plant_friction"], "none");
        let rms: Vec<f64> = cases
            .iter()
            .map(|c| c["rms_task_error_mm"].as_f64().unwrap())
            .collect();
        // measured 0.1403 mm uncompensated and 0.0138..0.0141 mm for the other three (10x
        // lower): within 20 %, and at least 8x lower
        assert!((rms[0] / 0.1403 - 1.0).abs() < 0.2, "{rms:?}");
        assert!(rms[1..].iter().all(|&r| r < rms[0] / 8.0), "{rms:?}");
        assert!(is_png(&out.join("compare.png")) && is_png(&out.join("compare_errors.png")));
    }

    /// The default arguments are the embedded scenario into `./out`.
    #[test]
    fn default_is_the_embedded_scenario_into_out() {
        let a = CompareArgs::default();
        assert!(a.scenario.is_none() && !a.quiet);
        assert_eq!(a.out, PathBuf::from("out"));
    }
}
