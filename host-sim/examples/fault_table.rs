//! The fault tables of the README: every shipped fault scenario (both structures) with the
//! fault each drive latched, the detection latency, when each axis reacted, and the peak joint
//! speed and current after the fault; then the clean scenarios' false trips.
//!
//! `cargo run --release -p host-sim --example fault_table`

use host_sim::runner::Runner;
use host_sim::scenario::Scenario;

fn main() -> Result<(), String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    println!(
        "| scenario | structure | fault (joint) | latency, ms | reaction, ms after injection (shoulder, elbow) | peak speed after, rad/s (shoulder, elbow) | peak current, A |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut clean = Vec::new();
    for path in &files {
        let sc = Scenario::load(path)?;
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let (_, m) = Runner::new(&sc)?.run(|_| {});
        let Some(at) = sc.faults.first().map(|f| f.at()) else {
            clean.push((name, m.faults.len(), sc.simulation.duration));
            continue;
        };
        let from = m.contact.unwrap_or(at);
        let first = m.faults.first();
        let ms = |t: Option<f64>| t.map_or("-".into(), |t| format!("{:.2}", (t - at) * 1e3));
        println!(
            "| {} | {:?} | {} | {} | {}, {} | {:.2}, {:.2} | {:.1}, {:.1} |",
            name.trim_end_matches(".toml"),
            sc.control.structure,
            first.map_or("none".into(), |f| format!(
                "{} ({:?})",
                f.fault.name(),
                f.joint
            )),
            first.map_or("-".into(), |f| format!("{:.2}", (f.t - from) * 1e3)),
            ms(m.reactions[0]),
            ms(m.reactions[1]),
            m.peak_speed_after_fault[0],
            m.peak_speed_after_fault[1],
            m.peak_current_a[0],
            m.peak_current_a[1],
        );
    }
    println!();
    println!("| clean scenario | faults | simulated, s |");
    println!("|---|---|---|");
    for (name, n, d) in clean {
        println!("| {} | {n} | {d} |", name.trim_end_matches(".toml"));
    }
    Ok(())
}
