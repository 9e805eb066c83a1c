//! `cycle-count`: executed instructions and estimated Cortex-M4 cycles of firmware-core's hot
//! functions, measured by emulating the release thumbv7em ELF of `boards/qemu-m4f --bin cycles`
//! (unicorn-engine: the Cortex-M4 model, FPU on).
//!
//! Usage: `cycle-count ELF [--json OUT] [--baseline FILE]`. With `--baseline` it exits 1 if any
//! instruction count grew by more than 10 % over the committed figures.
//!
//! Cycle estimate (ARM Cortex-M4 TRM, per executed instruction): 1, plus 13 for VDIV/VSQRT,
//! +1 for loads, N for LDM/STM/PUSH/POP/VPUSH/VPOP of N registers, +2 for a taken branch
//! (pipeline refill). No wait states, no pipelining of consecutive loads: an upper-side estimate;
//! only DWT CYCCNT on a board gives true cycles. Instructions inside an IT block whose condition
//! fails are not reported by unicorn's code hook; they are added back (each costs a cycle).

use std::collections::BTreeMap;
use std::process::ExitCode;

use object::{Object, ObjectSection, ObjectSegment, ObjectSymbol};
use serde_json::{Value, json};
use unicorn_engine::{Arch, ArmCpuModel, Mode, Prot, RegisterARM, Unicorn};

const FLASH: u64 = 0x0000_0000;
const RAM: u64 = 0x2000_0000;
const SIZE: u64 = 4 << 20;
/// Unmapped return address: the emulation stops when the callee returns here.
const SENTINEL: u64 = 0x0300_0000;
const CASES: [&str; 4] = ["rest", "sliding", "saturated", "faulted"];
/// The arm-reference cases (boards/hot-cases `REFERENCE_CASES`: ticks since the motion started).
const REFERENCE_CASES: [&str; 4] = ["ramp", "10s", "86400s", "1e6s"];
/// Clock of the STM32G4 the budget is stated for.
const CLOCK_HZ: f64 = 170e6;

#[derive(Default, Clone, Copy)]
struct Count {
    instructions: u64,
    cycles: u64,
}

fn is_32bit(hw: u16) -> bool {
    matches!(hw >> 11, 0b11101..=0b11111)
}

/// Estimated cycles of one executed instruction (see the module docs); `taken` if the next
/// executed address is not the fall-through.
fn cycles(hw1: u16, hw2: u16, wide: bool, taken: bool) -> u64 {
    let mut c = 1;
    if wide {
        // VDIV.F32 / VSQRT.F32
        if (hw1 & 0xFFB0) == 0xEE80 && (hw2 & 0x0E50) == 0x0A00 {
            c = 14;
        } else if (hw1 & 0xFFBF) == 0xEEB1 && (hw2 & 0x0ED0) == 0x0AC0 {
            c = 14;
        } else if (hw1 & 0xFE00) == 0xF800 {
            // LDR/STR(B/H).W
            c = 2;
        } else if (hw1 & 0xFE40) == 0xE800 && (hw1 & 0x0180) != 0 {
            // LDM/STM.W
            c = 1 + u64::from(hw2.count_ones());
        } else if (hw1 & 0xFE00) == 0xEC00 || (hw1 & 0xFE00) == 0xED00 {
            // VLDR/VSTR, VLDM/VSTM, VPUSH/VPOP: imm8 words
            let words = u64::from(hw2 & 0xFF);
            c = if (hw1 & 0xFF00) == 0xED00 && (hw1 & 0x0020) == 0 {
                2
            } else {
                1 + words.max(1)
            };
        }
    } else {
        match hw1 >> 11 {
            0b01001 | 0b01100 | 0b01101 | 0b01110 | 0b01111 | 0b10000 | 0b10001 | 0b10010
            | 0b10011 => c = 2,
            0b01010 | 0b01011 => c = 2,
            _ => {}
        }
        // PUSH / POP
        if (hw1 & 0xF600) == 0xB400 {
            c = 1 + u64::from((hw1 & 0x1FF).count_ones());
        }
        // LDMIA/STMIA
        if (hw1 >> 12) == 0b1100 {
            c = 1 + u64::from((hw1 & 0xFF).count_ones());
        }
    }
    if taken {
        c += 2;
    }
    c
}

struct Emu<'a> {
    uc: Unicorn<'a, ()>,
    /// Addresses executed by the last call (for `CYCLE_PROFILE`).
    last_trace: Vec<u64>,
}

impl Emu<'_> {
    fn new(elf: &[u8]) -> Result<(Self, BTreeMap<String, u64>), String> {
        let file = object::File::parse(elf).map_err(|e| e.to_string())?;
        let mut uc =
            Unicorn::new(Arch::ARM, Mode::THUMB | Mode::MCLASS).map_err(|e| format!("{e:?}"))?;
        uc.ctl_set_cpu_model(ArmCpuModel::CORTEX_M4 as i32)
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
        // FPU on: CPACR CP10/CP11 full access, FPEXC.EN
        uc.reg_write(RegisterARM::C1_C0_2, 0xF << 20)
            .map_err(|e| format!("{e:?}"))?;
        uc.reg_write(RegisterARM::FPEXC, 0x4000_0000)
            .map_err(|e| format!("{e:?}"))?;
        let symbols = file
            .symbols()
            .filter_map(|s| Some((s.name().ok()?.to_string(), s.address())))
            .collect();
        Ok((
            Self {
                uc,
                last_trace: Vec::new(),
            },
            symbols,
        ))
    }

    /// Call `addr(arg)` and count what it executes.
    fn call(&mut self, addr: u64, arg: u64) -> Result<Count, String> {
        let uc = &mut self.uc;
        uc.reg_write(RegisterARM::SP, RAM + SIZE - 0x100)
            .map_err(|e| format!("{e:?}"))?;
        uc.reg_write(RegisterARM::LR, SENTINEL | 1)
            .map_err(|e| format!("{e:?}"))?;
        uc.reg_write(RegisterARM::R0, arg)
            .map_err(|e| format!("{e:?}"))?;
        let trace = std::rc::Rc::new(std::cell::RefCell::new(Vec::<(u64, u32)>::new()));
        let t = trace.clone();
        let hook = uc
            .add_code_hook(FLASH, FLASH + SIZE, move |_, a, size| {
                t.borrow_mut().push((a, size))
            })
            .map_err(|e| format!("{e:?}"))?;
        let r = uc.emu_start(addr | 1, SENTINEL, 0, 2_000_000);
        uc.remove_hook(hook).map_err(|e| format!("{e:?}"))?;
        r.map_err(|e| format!("emulation of {addr:#x} failed: {e:?}"))?;
        let trace = trace.borrow();
        self.last_trace = trace.iter().map(|p| p.0).collect();
        let read16 = |uc: &Unicorn<()>, a: u64| -> u16 {
            let mut b = [0u8; 2];
            let _ = uc.mem_read(a, &mut b);
            u16::from_le_bytes(b)
        };
        let mut n = Count::default();
        for (k, &(a, size)) in trace.iter().enumerate() {
            let hw1 = read16(uc, a);
            let hw2 = read16(uc, a + 2);
            let wide = size == 4 || is_32bit(hw1);
            let next = trace.get(k + 1).map_or(SENTINEL, |p| p.0);
            let fall = a + u64::from(size);
            let taken = next != fall;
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
                    .filter(|q| covered.contains(&q.0))
                    .count() as u64;
                let skipped = len.saturating_sub(reported);
                n.instructions += skipped;
                n.cycles += skipped;
                n.instructions += 1;
                n.cycles += 1;
                continue;
            }
            n.instructions += 1;
            n.cycles += cycles(
                hw1,
                hw2,
                wide,
                taken && !(k + 1 < trace.len() && trace[k + 1].0 == fall),
            );
        }
        Ok(n)
    }
}

fn run(elf_path: &str) -> Result<Value, String> {
    let elf = std::fs::read(elf_path).map_err(|e| format!("{elf_path}: {e}"))?;
    let (mut emu, syms) = Emu::new(&elf)?;
    let sym = |n: &str| {
        syms.get(n)
            .copied()
            .ok_or_else(|| format!("{elf_path}: no symbol {n}"))
    };
    let setup = emu.call(sym("bench_setup")?, 0)?;
    let mut out = Vec::new();
    let mut push = |name: &str, case: &str, c: Count, base: Count| {
        let ins = c.instructions.saturating_sub(base.instructions);
        let cyc = c.cycles.saturating_sub(base.cycles);
        out.push(
            json!({"name": name, "case": case, "instructions": ins, "cycles_est": cyc,
            "budget_pct_20khz": 100.0 * cyc as f64 / (CLOCK_HZ / 20e3),
            "budget_pct_40khz": 100.0 * cyc as f64 / (CLOCK_HZ / 40e3)}),
        );
    };
    // CYCLE_PROFILE=bench_fn prints where that entry's instructions go (case 1), by symbol
    if let Ok(name) = std::env::var("CYCLE_PROFILE") {
        emu.call(sym("bench_reset_axis")?, 0)?;
        emu.call(sym(&name)?, 1)?;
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
        v.sort_by(|a, b| b.1.cmp(&a.1));
        for (f, n) in v.iter().take(15) {
            eprintln!("{n:>8}  {f}");
        }
    }
    for (k, case) in CASES.iter().enumerate() {
        let arg = k as u64;
        let base = emu.call(sym("bench_empty")?, arg)?;
        emu.call(sym("bench_reset_axis")?, 0)?;
        let full = emu.call(sym("bench_cascade_tick")?, arg)?;
        let current = emu.call(sym("bench_cascade_tick")?, arg)?;
        push("cascade_tick_full", case, full, base);
        push("cascade_tick_current_only", case, current, base);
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
    }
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
        json!({"elf": elf_path, "setup_instructions": setup.instructions, "flash_bytes": flash, "ram_bytes": ram,
        "axis_state_bytes": axis_bytes, "clock_hz": CLOCK_HZ, "functions": out}),
    )
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let Some(elf) = args.get(1) else {
        eprintln!("usage: cycle-count ELF [--json OUT] [--baseline FILE]");
        return ExitCode::from(2);
    };
    let opt = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
    };
    let report = match run(elf) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("cycle-count: {e}");
            return ExitCode::from(2);
        }
    };
    println!(
        "{:<28} {:<10} {:>12} {:>11} {:>9} {:>9}",
        "function", "case", "instructions", "cycles est", "% 20 kHz", "% 40 kHz"
    );
    let funcs = report["functions"].as_array().cloned().unwrap_or_default();
    for f in &funcs {
        println!(
            "{:<28} {:<10} {:>12} {:>11} {:>8.2}% {:>8.2}%",
            f["name"].as_str().unwrap_or(""),
            f["case"].as_str().unwrap_or(""),
            f["instructions"].as_u64().unwrap_or(0),
            f["cycles_est"].as_u64().unwrap_or(0),
            f["budget_pct_20khz"].as_f64().unwrap_or(0.0),
            f["budget_pct_40khz"].as_f64().unwrap_or(0.0)
        );
    }
    println!(
        "flash {} B, RAM {} B, one axis' state {} B (budget: {} cycles per 20 kHz tick at 170 MHz)",
        report["flash_bytes"],
        report["ram_bytes"],
        report["axis_state_bytes"],
        CLOCK_HZ / 20e3
    );
    if let Some(path) = opt("--json") {
        if let Err(e) = std::fs::write(
            path,
            serde_json::to_string_pretty(&report).unwrap_or_default() + "\n",
        ) {
            eprintln!("cycle-count: {path}: {e}");
            return ExitCode::from(2);
        }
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
        for b in base["functions"].as_array().cloned().unwrap_or_default() {
            let found = funcs
                .iter()
                .find(|f| f["name"] == b["name"] && f["case"] == b["case"]);
            let (Some(f), Some(was)) = (found, b["instructions"].as_u64()) else {
                continue;
            };
            let now = f["instructions"].as_u64().unwrap_or(u64::MAX);
            if now as f64 > 1.10 * was as f64 {
                eprintln!(
                    "cycle-count: {} / {}: {now} instructions, baseline {was} (+{:.1} %)",
                    b["name"],
                    b["case"],
                    100.0 * (now as f64 / was as f64 - 1.0)
                );
                failed = true;
            }
        }
        if failed {
            return ExitCode::from(1);
        }
        println!("within 10 % of the baseline {path}");
    }
    ExitCode::SUCCESS
}
