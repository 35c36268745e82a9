//! Synthetic "optical mapping" data for `mefsim fit`: a scenario run at hidden parameters, its
//! activation times sampled on a pixel grid, shifted by an unknown trigger offset, with
//! Gaussian noise and missing pixels.
//!
//! ```sh
//! cargo run --release --example synthetic_optical_map -- SCENARIO OUT.csv \
//!     [--set key=value ...] [--pixels 20] [--noise 1.0] [--missing 0.3] [--offset 12.5] [--seed 1]
//! ```
//!
//! The pixels are the centres of an n × n grid over the middle 90 % of the scenario's
//! rectangle (reference configuration). The noise is N(0, noise²) per pixel, the missing pixels
//! a random `missing` fraction, both from a fixed seed (splitmix64, Box–Muller), so the data
//! are reproducible bit for bit. `fits/synthetic-optical-map.csv` was made with
//! `fits/biaxial-target.toml --set diffusion.d1=0.037 --set diffusion.d2=-0.0013`.

use mefsim::io::config::Scenario;
use mefsim::studies::fit::objective::model_times;
use std::fmt::Write as _;
use std::path::PathBuf;

/// splitmix64: a small, well-mixed deterministic generator.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

struct Args {
    scenario: PathBuf,
    out: PathBuf,
    set: Vec<String>,
    pixels: usize,
    noise: f64,
    missing: f64,
    offset: f64,
    seed: u64,
}

fn parse() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let usage = "usage: synthetic_optical_map SCENARIO OUT.csv [--set k=v] [--pixels N] [--noise S] [--missing F] [--offset T] [--seed K]";
    let scenario = it.next().ok_or(usage)?.into();
    let out = it.next().ok_or(usage)?.into();
    let mut a = Args {
        scenario,
        out,
        set: Vec::new(),
        pixels: 20,
        noise: 1.0,
        missing: 0.3,
        offset: 12.5,
        seed: 1,
    };
    while let Some(flag) = it.next() {
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let num = |v: &str| v.parse::<f64>().map_err(|e| format!("{flag} {v}: {e}"));
        match flag.as_str() {
            "--set" => a.set.push(value),
            "--pixels" => a.pixels = value.parse().map_err(|e| format!("--pixels: {e}"))?,
            "--noise" => a.noise = num(&value)?,
            "--missing" => a.missing = num(&value)?,
            "--offset" => a.offset = num(&value)?,
            "--seed" => a.seed = value.parse().map_err(|e| format!("--seed: {e}"))?,
            _ => return Err(format!("unknown flag {flag}\n{usage}")),
        }
    }
    Ok(a)
}

fn main() -> Result<(), String> {
    let a = parse()?;
    let s = Scenario::load(&a.scenario, &a.set).map_err(|e| e.to_string())?;
    let [lx, ly] = s.mesh.size;
    let n = a.pixels.max(2);
    let pixels: Vec<[f64; 2]> = (0..n * n)
        .map(|k| {
            let (i, j) = ((k % n) as f64, (k / n) as f64);
            [
                lx * (0.05 + 0.9 * (i + 0.5) / n as f64),
                ly * (0.05 + 0.9 * (j + 0.5) / n as f64),
            ]
        })
        .collect();
    let times =
        model_times(&s, &pixels).map_err(|(status, reason)| format!("{status:?}: {reason}"))?;
    let mut rng = SplitMix(a.seed);
    let mut csv = format!(
        "# synthetic optical map: {} with {:?}; {n} x {n} pixels, noise sd {}, {} missing, offset {}, seed {}\nx,y,t\n",
        a.scenario.display(),
        a.set,
        a.noise,
        a.missing,
        a.offset,
        a.seed
    );
    for (p, t) in pixels.iter().zip(&times) {
        let noisy = t + a.offset + a.noise * rng.normal();
        if rng.uniform() < a.missing {
            let _ = writeln!(csv, "{:.4},{:.4},", p[0], p[1]);
        } else {
            let _ = writeln!(csv, "{:.4},{:.4},{noisy:.3}", p[0], p[1]);
        }
    }
    std::fs::write(&a.out, csv).map_err(|e| format!("{}: {e}", a.out.display()))?;
    println!("wrote {} pixels to {}", pixels.len(), a.out.display());
    Ok(())
}
