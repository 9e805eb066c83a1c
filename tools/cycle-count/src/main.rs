//! `cycle-count`: executed instructions and estimated Cortex-M4 cycles of firmware-core's hot
//! functions, measured by emulating the release thumbv7em ELF of `boards/qemu-m4f --bin cycles`
//! (unicorn-engine: the Cortex-M4 model, FPU on).
//!
//! Usage: `cycle-count ELF [--armv6m] [--json OUT] [--baseline FILE]` (`--armv6m`: a thumbv6m build, on
//! unicorn's Cortex-M0, charged as a Cortex-M0+). With `--baseline` it exits 1 if any
//! instruction count grew by more than 10 % over the committed figures.
//!
//! Two cycle figures per call, from [`model`] (the Cortex-M4 TRM's charge per instruction
//! class; the module states each): at zero wait states, and from the STM32G474's flash at
//! 170 MHz (4 wait states behind the ART accelerator, cold caches). Instructions inside an IT
//! block whose condition fails are not reported by unicorn's code hook; they are added back
//! (each costs a cycle).

mod model;

use std::collections::BTreeMap;
use std::process::ExitCode;

use object::{Object, ObjectSection, ObjectSegment, ObjectSymbol};
use serde_json::{Value, json};
use unicorn_engine::{Arch, ArmCpuModel, Mode, Prot, RegisterARM, Unicorn};

use model::is_32bit;

const FLASH: u64 = 0x0000_0000;
const RAM: u64 = 0x2000_0000;
const SIZE: u64 = 4 << 20;
/// Unmapped return address: the emulation stops when the callee returns here.
const SENTINEL: u64 = 0x0300_0000;
const CASES: [&str; 4] = ["rest", "sliding", "saturated", "faulted"];
/// The trajectory generator's cases (boards/hot-cases `Bench::trajectory`).
const TRAJECTORY_CASES: [&str; 6] = [
    "plan_cruise",
    "plan_braking",
    "retarget_synchronised",
    "points_sample",
    "plan_peak",
    "retarget_braking",
];
/// The arm-reference cases (boards/hot-cases `REFERENCE_CASES`: ticks since the motion started).
const REFERENCE_CASES: [&str; 4] = ["ramp", "10s", "86400s", "1e6s"];
/// Clock of the STM32G4 the budget is stated for.
const CLOCK_HZ: f64 = 170e6;

#[derive(Default, Clone, Copy)]
struct Count {
    instructions: u64,
    /// Zero wait states.
    cycles: u64,
    /// From the STM32G474's flash.
    flash: u64,
}

struct Emu<'a> {
    uc: Unicorn<'a, ()>,
    /// An ARMv6-M build, charged as a Cortex-M0+ (no flash figure).
    v6m: bool,
    /// Addresses executed by the last call (for `CYCLE_PROFILE`).
    last_trace: Vec<u64>,
}

impl Emu<'_> {
    fn new(elf: &[u8], v6m: bool) -> Result<(Self, BTreeMap<String, u64>), String> {
        let file = object::File::parse(elf).map_err(|e| e.to_string())?;
        let mut uc =
            Unicorn::new(Arch::ARM, Mode::THUMB | Mode::MCLASS).map_err(|e| format!("{e:?}"))?;
        // an ARMv6-M build on the Cortex-M0 model: an instruction it lacks would fault
        let model = if v6m {
            ArmCpuModel::CORTEX_M0
        } else {
            ArmCpuModel::CORTEX_M4
        };
        uc.ctl_set_cpu_model(model as i32)
            .map_err(|e| format!("{e:?}"))?;
        uc.mem_map(FLASH, SIZE, Prot::ALL)
            .map_err(|e| format!("{e:?}"))?;
        uc.mem_map(RAM, SIZE, Prot::ALL)
            .map_err(|e| format!("{e:?}"))?;
        for seg in file.segments() {
            let data = seg.data().map_err(|e| e.to_string())?;
            if !data.is_empty() {
                uc.mem_write(seg.address(), data)
                    .map_err(|e| format!("{e:?}"))?;
            }
        }
        // FPU on: CPACR CP10/CP11 full access, FPEXC.EN (the M4 only)
        if !v6m {
            uc.reg_write(RegisterARM::C1_C0_2, 0xF << 20)
                .map_err(|e| format!("{e:?}"))?;
            uc.reg_write(RegisterARM::FPEXC, 0x4000_0000)
                .map_err(|e| format!("{e:?}"))?;
        }
        let symbols = file
            .symbols()
            .filter_map(|s| Some((s.name().ok()?.to_string(), s.address())))
            .collect();
        Ok((
            Self {
                uc,
                v6m,
                last_trace: Vec::new(),
            },
            symbols,
        ))
    }

    /// A fresh stack, the return to [`SENTINEL`] and `arg` in R0: a call about to start.
    fn enter(&mut self, arg: u64) -> Result<(), String> {
        let uc = &mut self.uc;
        uc.reg_write(RegisterARM::SP, RAM + SIZE - 0x100)
            .map_err(|e| format!("{e:?}"))?;
        uc.reg_write(RegisterARM::LR, SENTINEL | 1)
            .map_err(|e| format!("{e:?}"))?;
        uc.reg_write(RegisterARM::R0, arg)
            .map_err(|e| format!("{e:?}"))
    }

    /// Call `addr(arg)` without counting (set-up, inputs); returns R0.
    fn run_only(&mut self, addr: u64, arg: u64) -> Result<u32, String> {
        self.enter(arg)?;
        let uc = &mut self.uc;
        uc.emu_start(addr | 1, SENTINEL, 0, 0)
            .map_err(|e| format!("emulation of {addr:#x} failed: {e:?}"))?;
        Ok(uc.reg_read(RegisterARM::R0).map_err(|e| format!("{e:?}"))? as u32)
    }

    /// Call `addr(arg)` and count what it executes.
    fn call(&mut self, addr: u64, arg: u64) -> Result<Count, String> {
        self.enter(arg)?;
        let uc = &mut self.uc;
        // each instruction's address, size and the core registers before it executes (what
        // changed between two of them is what the first wrote)
        let trace = std::rc::Rc::new(std::cell::RefCell::new(Vec::<Step>::new()));
        let t = trace.clone();
        let hook = uc
            .add_code_hook(FLASH, FLASH + SIZE, move |uc, a, size| {
                let mut regs = [0u32; 15];
                for (r, reg) in regs.iter_mut().zip(CORE_REGISTERS) {
                    *r = uc.reg_read(reg).unwrap_or(0) as u32;
                }
                t.borrow_mut().push(Step {
                    addr: a,
                    size,
                    regs,
                })
            })
            .map_err(|e| format!("{e:?}"))?;
        // blocks translated before the hook existed (by `run_only`) would run without it
        uc.ctl_flush_tb().map_err(|e| format!("{e:?}"))?;
        let r = uc.emu_start(addr | 1, SENTINEL, 0, 20_000_000);
        uc.remove_hook(hook).map_err(|e| format!("{e:?}"))?;
        uc.ctl_flush_tb().map_err(|e| format!("{e:?}"))?;
        r.map_err(|e| format!("emulation of {addr:#x} failed: {e:?}"))?;
        let trace = trace.borrow();
        self.last_trace = trace.iter().map(|p| p.addr).collect();
        let read16 = |uc: &Unicorn<()>, a: u64| -> u16 {
            let mut b = [0u8; 2];
            let _ = uc.mem_read(a, &mut b);
            u16::from_le_bytes(b)
        };
        let mut n = Count::default();
        let mut flash = model::Flash::new();
        let mut previous: Option<(model::Class, usize)> = None;
        let mut jumped = true;
        for (k, step) in trace.iter().enumerate() {
            let a = step.addr;
            let hw1 = read16(uc, a);
            let hw2 = read16(uc, a + 2);
            let next = trace.get(k + 1).map_or(SENTINEL, |p| p.addr);
            let fall = a + u64::from(step.size);
            // IT block: the instructions it covers, some of which may not be reported
            if (hw1 & 0xFF00) == 0xBF00 && (hw1 & 0x000F) != 0 {
                let len = 4 - (hw1 & 0xF).trailing_zeros() as u64;
                let mut p = fall;
                let mut covered = Vec::new();
                for _ in 0..len {
                    let h = read16(uc, p);
                    covered.push(p);
                    p += if is_32bit(h) { 4 } else { 2 };
                }
                let reported = trace[k + 1..]
                    .iter()
                    .take(len as usize)
                    .filter(|q| covered.contains(&q.addr))
                    .count() as u64;
                let skipped = len.saturating_sub(reported);
                // the IT itself and each instruction whose condition failed: a cycle each
                n.instructions += 1 + skipped;
                n.cycles += 1 + skipped;
                n.flash += 1 + skipped + flash.stall(a, jumped, 1 + skipped, None);
                previous = Some((model::Class::Single, k));
                jumped = false;
                continue;
            }
            let class = model::classify(hw1, hw2);
            // a branch pays the refill when the next instruction is not the fall-through;
            // another instruction followed by a jump is one whose IT successors were skipped
            let taken = next != fall && matches!(class, model::Class::Branch { .. });
            let mut c = if self.v6m {
                model::cycles_v6m(hw1, hw2, next != fall)
            } else {
                class.cycles(taken)
            };
            if !self.v6m
                && class.addresses_memory()
                && let Some((before, kb)) = previous
                && !before.is_memory()
                && !matches!(before, model::Class::Branch { .. })
            {
                let written = |r: u8| {
                    let r = usize::from(r);
                    r < 15 && trace[kb].regs[r] != step.regs[r]
                };
                if model::address_registers(hw1, hw2)
                    .into_iter()
                    .flatten()
                    .any(written)
                {
                    c += 1;
                }
            }
            let literal = model::literal_address(a, hw1, hw2);
            n.instructions += 1;
            n.cycles += c;
            n.flash += c + flash.stall(a, jumped, c, literal);
            previous = Some((class, k));
            jumped = next != fall;
        }
        Ok(n)
    }
}

/// One executed instruction: its address, size and the core registers before it ran.
struct Step {
    addr: u64,
    size: u32,
    regs: [u32; 15],
}

/// R0..R12, SP, LR: the registers an instruction writes that an address may use.
const CORE_REGISTERS: [RegisterARM; 15] = [
    RegisterARM::R0,
    RegisterARM::R1,
    RegisterARM::R2,
    RegisterARM::R3,
    RegisterARM::R4,
    RegisterARM::R5,
    RegisterARM::R6,
    RegisterARM::R7,
    RegisterARM::R8,
    RegisterARM::R9,
    RegisterARM::R10,
    RegisterARM::R11,
    RegisterARM::R12,
    RegisterARM::SP,
    RegisterARM::LR,
];

/// A count as JSON, less `base` (the call overhead), with its share of a tick at 170 MHz.
fn count_json(c: Count, base: Count, v6m: bool) -> Value {
    let ins = c.instructions.saturating_sub(base.instructions);
    let cyc = c.cycles.saturating_sub(base.cycles);
    // the flash model is the STM32G474's: none for an ARMv6-M part
    let flash = (!v6m).then(|| c.flash.saturating_sub(base.flash));
    // shares of the STM32G474's tick: not for an ARMv6-M part
    let pct = |rate: f64| (!v6m).then(|| 100.0 * cyc as f64 / (CLOCK_HZ / rate));
    json!({"instructions": ins, "cycles_0ws": cyc, "cycles_flash": flash,
        "budget_pct_20khz": pct(20e3), "budget_pct_40khz": pct(40e3)})
}

/// The loop schedule's period the summary prints by, ticks (checked against the harness's
/// `BENCH_SCHEDULE_PERIOD`).
const SCHEDULE_PERIOD: usize = 20;
/// Periods of the schedule counted per structure.
const STACK_PERIODS: usize = 2;
/// The stack benches' cases.
const STRUCTURES: [&str; 2] = ["cascade", "computed_torque"];

fn run(elf_path: &str, v6m: bool) -> Result<Value, String> {
    let elf = std::fs::read(elf_path).map_err(|e| format!("{elf_path}: {e}"))?;
    let (mut emu, syms) = Emu::new(&elf, v6m)?;
    let sym = |n: &str| {
        syms.get(n)
            .copied()
            .ok_or_else(|| format!("{elf_path}: no symbol {n}"))
    };
    let period = syms.get("BENCH_SCHEDULE_PERIOD").map(|&a| {
        let mut b = [0u8; 4];
        let _ = emu.uc.mem_read(a, &mut b);
        u32::from_le_bytes(b) as usize
    });
    if period != Some(SCHEDULE_PERIOD) {
        return Err(format!(
            "{elf_path}: BENCH_SCHEDULE_PERIOD is {period:?}, the counter expects {SCHEDULE_PERIOD}"
        ));
    }
    for setup in ["bench_setup", "bench_stack_setup"] {
        match emu.run_only(sym(setup)?, 0)? {
            0 => {}
            n => return Err(format!("{setup} failed at its step {n}")),
        }
    }
    let mut out = Vec::new();
    let mut push = |name: &str, case: &str, c: Count, base: Count| {
        let mut v = count_json(c, base, v6m);
        v["name"] = json!(name);
        v["case"] = json!(case);
        out.push(v);
    };
    for (k, case) in CASES.iter().enumerate() {
        let arg = k as u64;
        let base = emu.call(sym("bench_empty")?, arg)?;
        emu.call(sym("bench_reset_axis")?, 0)?;
        let full = emu.call(sym("bench_cascade_tick")?, arg)?;
        let current = emu.call(sym("bench_cascade_tick")?, arg)?;
        push("cascade_tick_full", case, full, base);
        push("cascade_tick_current_only", case, current, base);
        emu.call(sym("bench_reset_filtered")?, 0)?;
        push(
            "cascade_tick_full_filters_dob",
            case,
            emu.call(sym("bench_filtered_tick")?, arg)?,
            base,
        );
        push(
            "cascade_tick_current_mode_filters_dob",
            case,
            emu.call(sym("bench_filtered_current_tick")?, arg)?,
            base,
        );
        push(
            "current_loop_step",
            case,
            emu.call(sym("bench_current_loop")?, arg)?,
            base,
        );
        push(
            "lugre_observer_step",
            case,
            emu.call(sym("bench_lugre_observer")?, arg)?,
            base,
        );
        push(
            "computed_torque_step",
            case,
            emu.call(sym("bench_computed_torque")?, arg)?,
            base,
        );
        push(
            "fault_monitor_check",
            case,
            emu.call(sym("bench_fault_monitor")?, arg)?,
            base,
        );
        push(
            "winding_temperature",
            case,
            emu.call(sym("bench_winding_temperature")?, arg)?,
            base,
        );
        push(
            "cogging_lookup",
            case,
            emu.call(sym("bench_cogging_lookup")?, arg)?,
            base,
        );
        push(
            "cogging_record",
            case,
            emu.call(sym("bench_cogging_record")?, arg)?,
            base,
        );
        push(
            "motor_id_step",
            case,
            emu.call(sym("bench_motor_id_step")?, arg)?,
            base,
        );
    }
    // the trajectory generator: cases of its own (boards/hot-cases Bench::trajectory)
    for (k, case) in TRAJECTORY_CASES.iter().enumerate() {
        let arg = k as u64;
        let base = emu.call(sym("bench_empty")?, arg)?;
        push(
            "trajectory",
            case,
            emu.call(sym("bench_trajectory")?, arg)?,
            base,
        );
    }
    // the motor identification's last Motion tick: one case (boards/hot-cases motor_id_end)
    let base = emu.call(sym("bench_empty")?, 0)?;
    push(
        "motor_id_end",
        "end_of_motion",
        emu.call(sym("bench_motor_id_end")?, 0)?,
        base,
    );
    // the arm task's reference has cases of its own (boards/hot-cases REFERENCE_TICKS)
    for (k, case) in REFERENCE_CASES.iter().enumerate() {
        let arg = k as u64;
        let base = emu.call(sym("bench_empty")?, arg)?;
        push(
            "arm_reference",
            case,
            emu.call(sym("bench_arm_reference")?, arg)?,
            base,
        );
    }
    // the two-axis stack, tick by tick through the schedule
    let mut stacks = Vec::new();
    // the two structures, then the cascade stack with a motor identification on it (the
    // shoulder's, in its Settle state: boards/hot-cases StackBench::identifying)
    let benches = STRUCTURES
        .iter()
        .map(|s| (*s, "bench_stack"))
        .chain([("cascade_motor_id", "bench_motor_id_stack")]);
    for (k, (structure, bench)) in benches.enumerate() {
        let arg = k as u64;
        let entry = |what: &str| sym(&format!("{bench}_{what}"));
        let base = emu.call(sym("bench_empty")?, arg)?;
        let mut ticks = Vec::new();
        for t in 0..STACK_PERIODS * SCHEDULE_PERIOD {
            emu.run_only(entry("prepare")?, arg)?;
            let c = emu.call(entry("tick")?, arg)?;
            let mut v = count_json(c, base, v6m);
            v["tick"] = json!(t);
            v["phase"] = json!(t % SCHEDULE_PERIOD);
            ticks.push(v);
        }
        match emu.run_only(entry("not_operating")?, arg)? {
            0 => {}
            n => {
                return Err(format!(
                    "the {structure} stack was not operating in {n} of its counted ticks"
                ));
            }
        }
        let field = |key: &'static str| ticks.iter().map(move |t| t[key].as_u64().unwrap_or(0));
        let worst = |key: &'static str| field(key).max().unwrap_or(0);
        let mean = |key: &'static str| field(key).sum::<u64>() as f64 / ticks.len() as f64;
        let worst_tick = ticks
            .iter()
            .max_by_key(|t| t["cycles_0ws"].as_u64().unwrap_or(0))
            .map_or(0, |t| t["phase"].as_u64().unwrap_or(0));
        stacks.push(json!({
            "structure": structure,
            "ticks": ticks,
            "worst": {"instructions": worst("instructions"), "cycles_0ws": worst("cycles_0ws"),
                "cycles_flash": (!v6m).then(|| worst("cycles_flash")), "phase": worst_tick},
            "mean": {"instructions": mean("instructions"), "cycles_0ws": mean("cycles_0ws"),
                "cycles_flash": (!v6m).then(|| mean("cycles_flash"))},
        }));
    }
    // CYCLE_PROFILE=bench_fn prints where that entry's instructions go, by symbol, for case
    // CYCLE_PROFILE_CASE (default 1; for bench_stack_tick 0 cascade, 1 computed torque, in the
    // schedule's phase 0, the arm task's tick: after the counted ticks, a whole number of
    // periods)
    if let Ok(name) = std::env::var("CYCLE_PROFILE") {
        let case = std::env::var("CYCLE_PROFILE_CASE")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(1);
        emu.call(sym("bench_reset_axis")?, 0)?;
        if name == "bench_stack_tick" {
            emu.run_only(sym("bench_stack_prepare")?, case)?;
        }
        emu.call(sym(&name)?, case)?;
        let file = object::File::parse(&*elf).map_err(|e| e.to_string())?;
        let mut funcs: Vec<(u64, u64, String)> = file
            .symbols()
            .filter(|s| s.kind() == object::SymbolKind::Text && s.size() > 0)
            .map(|s| {
                (
                    s.address() & !1,
                    s.size(),
                    s.name().unwrap_or("?").to_string(),
                )
            })
            .collect();
        funcs.sort();
        let mut hist: BTreeMap<String, u64> = BTreeMap::new();
        for a in &emu.last_trace {
            let f = funcs
                .iter()
                .rev()
                .find(|f| f.0 <= *a && *a < f.0 + f.1)
                .map_or("?".to_string(), |f| f.2.clone());
            *hist.entry(f).or_default() += 1;
        }
        let mut v: Vec<_> = hist.into_iter().collect();
        v.sort_by_key(|e| std::cmp::Reverse(e.1));
        for (f, n) in v.iter().take(25) {
            eprintln!("{n:>8}  {f}");
        }
    }
    let file = object::File::parse(&*elf).map_err(|e| e.to_string())?;
    let (mut flash, mut ram) = (0u64, 0u64);
    for s in file.sections() {
        let name = s.name().unwrap_or("");
        if [".vector_table", ".text", ".rodata"].contains(&name) {
            flash += s.size();
        } else if [".data", ".bss", ".uninit"].contains(&name) {
            ram += s.size();
            if name == ".data" {
                flash += s.size();
            }
        }
    }
    let axis_bytes = syms.get("BENCH_AXIS_BYTES").map(|&a| {
        let mut b = [0u8; 4];
        let _ = emu.uc.mem_read(a, &mut b);
        u32::from_le_bytes(b)
    });
    Ok(
        json!({"elf": elf_path, "isa": if v6m { "armv6m" } else { "armv7em" }, "flash_bytes": flash, "ram_bytes": ram,
        "axis_state_bytes": axis_bytes, "clock_hz": CLOCK_HZ, "functions": out, "stack": stacks}),
    )
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let Some(elf) = args.get(1) else {
        eprintln!("usage: cycle-count ELF [--armv6m] [--json OUT] [--baseline FILE]");
        return ExitCode::from(2);
    };
    let opt = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
    };
    let v6m = args.iter().any(|a| a == "--armv6m");
    let report = match run(elf, v6m) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("cycle-count: {e}");
            return ExitCode::from(2);
        }
    };
    println!(
        "{:<28} {:<10} {:>12} {:>10} {:>12} {:>9}",
        "function", "case", "instructions", "cycles 0WS", "cycles flash", "% 20 kHz"
    );
    let funcs = report["functions"].as_array().cloned().unwrap_or_default();
    let row = |name: &str, case: &str, f: &Value| {
        let or_dash = |v: &Value| {
            v.as_u64()
                .map_or_else(|| "-".to_string(), |x| x.to_string())
        };
        let pct = f["budget_pct_20khz"]
            .as_f64()
            .map_or_else(|| "-".to_string(), |p| format!("{p:.2}%"));
        println!(
            "{:<28} {:<10} {:>12} {:>10} {:>12} {:>9}",
            name,
            case,
            f["instructions"].as_u64().unwrap_or(0),
            f["cycles_0ws"].as_u64().unwrap_or(0),
            or_dash(&f["cycles_flash"]),
            pct,
        );
    };
    for f in &funcs {
        row(
            f["name"].as_str().unwrap_or(""),
            f["case"].as_str().unwrap_or(""),
            f,
        );
    }
    let stacks = report["stack"].as_array().cloned().unwrap_or_default();
    for s in &stacks {
        let name = format!("stack_tick {}", s["structure"].as_str().unwrap_or(""));
        for t in s["ticks"]
            .as_array()
            .into_iter()
            .flatten()
            .take(SCHEDULE_PERIOD)
        {
            row(&name, &format!("phase {}", t["phase"]), t);
        }
        let (w, m) = (&s["worst"], &s["mean"]);
        let flash = |v: &Value| {
            v.as_f64()
                .map_or_else(|| "-".to_string(), |x| format!("{x:.0}"))
        };
        println!(
            "{name}: worst {} instructions, {} cycles 0WS, {} from flash (phase {}); mean of {} ticks {:.0}, {:.0}, {}",
            w["instructions"],
            w["cycles_0ws"],
            flash(&w["cycles_flash"]),
            w["phase"],
            STACK_PERIODS * SCHEDULE_PERIOD,
            m["instructions"].as_f64().unwrap_or(0.0),
            m["cycles_0ws"].as_f64().unwrap_or(0.0),
            flash(&m["cycles_flash"]),
        );
    }
    println!(
        "flash {} B, RAM {} B, one axis' state {} B (budget: {} cycles per 20 kHz tick at 170 MHz)",
        report["flash_bytes"],
        report["ram_bytes"],
        report["axis_state_bytes"],
        CLOCK_HZ / 20e3
    );
    if let Some(path) = opt("--json")
        && let Err(e) = std::fs::write(
            path,
            serde_json::to_string_pretty(&report).unwrap_or_default() + "\n",
        )
    {
        eprintln!("cycle-count: {path}: {e}");
        return ExitCode::from(2);
    }
    if let Some(path) = opt("--baseline") {
        let base: Value = match std::fs::read_to_string(path)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
        {
            Ok(v) => v,
            Err(e) => {
                eprintln!("cycle-count: {path}: {e}");
                return ExitCode::from(2);
            }
        };
        let mut failed = false;
        let mut check = |what: String, now: Option<u64>, was: Option<u64>| match (now, was) {
            (Some(now), Some(was)) if now as f64 > 1.10 * was as f64 => {
                eprintln!(
                    "cycle-count: {what}: {now}, baseline {was} (+{:.1} %)",
                    100.0 * (now as f64 / was as f64 - 1.0)
                );
                failed = true;
            }
            (None, _) => {
                eprintln!("cycle-count: {what}: not measured (in the baseline)");
                failed = true;
            }
            _ => {}
        };
        for b in base["functions"].as_array().cloned().unwrap_or_default() {
            let found = funcs
                .iter()
                .find(|f| f["name"] == b["name"] && f["case"] == b["case"]);
            check(
                format!("{} / {} instructions", b["name"], b["case"]),
                found.and_then(|f| f["instructions"].as_u64()),
                b["instructions"].as_u64(),
            );
        }
        // the worst two-axis stack tick of each structure, instructions and cycles
        for b in base["stack"].as_array().cloned().unwrap_or_default() {
            let found = stacks.iter().find(|s| s["structure"] == b["structure"]);
            for key in ["instructions", "cycles_0ws", "cycles_flash"] {
                check(
                    format!("worst {} stack tick, {key}", b["structure"]),
                    found.and_then(|s| s["worst"][key].as_u64()),
                    b["worst"][key].as_u64(),
                );
            }
        }
        if failed {
            return ExitCode::from(1);
        }
        println!("within 10 % of the baseline {path}");
    }
    ExitCode::SUCCESS
}
