//! `mefsim reproduce all --out DIR [--quick]`: every figure of the paper (Figures 2a–6) as one
//! resumable job, each into `DIR/<figure>/` by [`super::reproduce::reproduce`], and one page,
//! `DIR/README.md`, that states each figure's resolution (read from its runs' summary.json),
//! its accuracy against the refinement studies of docs/coupling.md and docs/spirals.md, its
//! wall time, and embeds it.
//!
//! Resume: `DIR/all.json` records the options of the job from its start and every finished
//! figure (its printed lines and wall time); a rerun of the same command skips the finished
//! figures whose picture is still there (printing their recorded lines) and resumes the
//! interrupted one from what it left (fig2c point by point, the spiral runs from
//! their checkpoints). A folder holding a job of other options (`--quick`, `--set`) is
//! refused, so that one page never mixes resolutions.
//!
//! Disk space: before any figure starts, a job of the bundled outputs (no `--set`, which may
//! change them) is refused when the file system of `DIR` has less free space than the
//! figures still to make wrote in a measured job ([`FIGURE_BYTES`]; less what an interrupted
//! figure has written already), so that a job never runs for half an hour into a disk it
//! will fill.

use super::reproduce::{reproduce, Figure};
use super::StudyError;
use crate::io::atomic_write;
use crate::sim::observers::progress::Progress;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The paper's figures in the order they are made, with their titles.
const FIGURES: [(Figure, &str, &str); 7] = [
    (Figure::Fig2a, "fig2a", "ellipticity for unit stress"),
    (
        Figure::Fig2b,
        "fig2b",
        "admissible (D1, D2) under the 20 % stretch",
    ),
    (Figure::Fig2c, "fig2c", "CV_x / CV_y over (D1, D2)"),
    (
        Figure::Fig3,
        "fig3",
        "target patterns on the stretched slab",
    ),
    (Figure::Fig4, "fig4", "spirals in the stretched slab"),
    (Figure::Fig5, "fig5", "tensor glyphs of D0 C⁻¹, D and S"),
    (Figure::Fig6, "fig6", "spiral tips under mechanical pacing"),
];

/// The bytes each figure wrote into its folder at full resolution and with `--quick`, measured
/// (`du -sb`) after `mefsim reproduce all` with each: 39.6 GB and 0.48 GB in all. The check
/// asks for 10 % more than the figures still to make, for the file systems' own overhead
/// and for meshes that come out a few nodes larger.
const FIGURE_BYTES: [(&str, u64, u64); 7] = [
    ("fig2a", 2_536_038, 175_975),
    ("fig2b", 38_683_176, 9_829_824),
    ("fig2c", 15_456_237_728, 107_366_002),
    ("fig3", 791_502_448, 119_974_126),
    ("fig4", 10_586_601_492, 101_223_140),
    ("fig5", 531_725_372, 62_103_471),
    ("fig6", 12_188_279_610, 78_879_002),
];

/// Refuses a job of the bundled outputs whose remaining figures need more than the free space
/// of `out`'s file system (nothing to check with `--set`, or where the space is unknown); a
/// figure interrupted earlier counts what it still has to write.
fn check_space(out: &Path, job: &JobRecord, quick: bool) -> Result<(), StudyError> {
    if !job.set.is_empty() {
        return Ok(());
    }
    // The folder, or the nearest of its parents that exists (nothing is created before).
    let existing = out.ancestors().find(|p| p.exists()).unwrap_or(out);
    let Some(available) = crate::io::available_space(existing) else {
        return Ok(());
    };
    let remaining = remaining_bytes(out, job, quick);
    let needed = remaining + remaining / 10;
    if available >= needed {
        return Ok(());
    }
    let size = |b: u64| {
        if b >= 1_000_000_000 {
            format!("{:.1} GB", b as f64 / 1e9)
        } else {
            format!("{:.0} MB", b as f64 / 1e6)
        }
    };
    Err(StudyError::DiskSpace {
        path: out.to_path_buf(),
        message: format!(
            "the figures still to make need about {} and the file system has {} free: free some space or give --out on a larger disk (a job with --set is not checked)",
            size(needed),
            size(available)
        ),
    })
}

/// The bytes the figures of `job` still to make in `out` will write: each figure not done (not
/// recorded with its picture in place, as the job decides), less what an interrupted one has
/// written already.
fn remaining_bytes(out: &Path, job: &JobRecord, quick: bool) -> u64 {
    FIGURE_BYTES
        .iter()
        .filter(|(name, ..)| done_earlier(out, job, name).is_none())
        .map(|&(name, full, fast)| {
            let bytes = if quick { fast } else { full };
            bytes.saturating_sub(folder_bytes(&out.join(name)))
        })
        .sum()
}

/// The record of figure `name` where the job has it and its picture is in place: a figure kept,
/// not made again.
fn done_earlier<'a>(out: &Path, job: &'a JobRecord, name: &str) -> Option<&'a FigureRecord> {
    let picture = out.join(name).join(format!("{name}.png"));
    job.figures.get(name).filter(|_| picture.is_file())
}

/// The bytes of the files under `dir` (0 where it does not exist or cannot be read).
fn folder_bytes(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_dir() => folder_bytes(&e.path()),
            Ok(t) if t.is_file() => e.metadata().map_or(0, |m| m.len()),
            _ => 0,
        })
        .sum()
}

/// `all.json`: the job's options and its finished figures.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
struct JobRecord {
    quick: bool,
    set: Vec<String>,
    figures: BTreeMap<String, FigureRecord>,
}

/// A finished figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct FigureRecord {
    wall_seconds: f64,
    lines: Vec<String>,
}

/// The accuracy of a figure at the bundled resolution, from the refinement studies in docs/.
fn accuracy(name: &str, quick: bool) -> &'static str {
    if quick && !matches!(name, "fig2a" | "fig2b") {
        return "`--quick`: coarse meshes and steps for CI, not converged";
    }
    match name {
        "fig2a" => "closed form on a grid (spacing 0.01, `--quick` 0.05): exact at every grid point",
        "fig2b" => "the homogeneous stretch: stresses exact to rounding on any mesh (σ₁₁ = 11.92889, tests/cli/mechanics.rs)",
        "fig2c" => "h = 2 on meshes aligned with each point's loaded tensor, SBDF2 Δt = 0.05: ratio −0.3 % for (0, 0) (exact: 1), −0.6 % for (−0.01, 0.01) and +0.4 % for the stronger (−0.25, 0.25) against aligned h = 0.5 runs (that case 8 % low on an isotropic h = 2 mesh; docs/coupling.md); each point ends when its last probe activates, which leaves its CVs unchanged; the static stress of the loaded slab is solved once",
        "fig3" => "h = 1 aligned with the loaded tensor, SBDF2 Δt = 0.025: the slow CV_y of (−0.25, 0.25) 0.03 % from its Richardson limit (5.3 % above it on the isotropic mesh), CV_x and ratios within 0.1 % of h = 0.5 (docs/coupling.md)",
        "fig4" => "h = 1, SBDF2 Δt = 0.05: period 0.4 % above its mesh limit 25.60, +0.18 % from Δt (docs/spirals.md)",
        "fig5" => "glyphs of the fig4 and fig6 states: their resolution (docs/spirals.md)",
        "fig6" => "SBDF2 Δt = 0.025 against the paper's scheme at Δt = 0.001 (EP h = 2.5): activation at P1 within 0.04 %, tips over t = 400–427 within 0.89, a third of an element; mechanics h = 10 (at EP h = 2.5): tips within 0.10 on average (0.37 at most) of mechanics on the EP mesh, and a staggered update every time unit with the tensor extrapolated to the middle of each interval, 0.58 on average from updates every 0.25 with the same extrapolation (4.72 with the last update's tensor; docs/spirals.md); where the tissue is at rest (the (−0.5, 0.5) case after t ≈ 350) adaptive steps of up to 4 Δt (docs/verification.md, section 2c)",
        _ => "",
    }
}

/// Runs (or resumes) every figure into `out`; returns the lines to print.
///
/// # Errors
/// A folder holding a job of other options; the first figure that fails (the figures before
/// it stay recorded, a rerun resumes there); output failures.
pub fn reproduce_all(
    out: &Path,
    quick: bool,
    set: &[String],
    progress: Progress,
) -> Result<Vec<String>, StudyError> {
    let record_path = out.join("all.json");
    let mut job = read_record(&record_path, quick, set)?;
    check_space(out, &job, quick)?;
    std::fs::create_dir_all(out).map_err(|e| StudyError::output(out, e))?;
    // The options are on record before any figure starts: a killed first figure cannot let a
    // rerun with other options into the folder.
    write_record(&record_path, &job)?;
    let mut lines = Vec::new();
    for (figure, name, _) in FIGURES {
        if let Some(done) = done_earlier(out, &job, name) {
            lines.push(format!(
                "{name}: done earlier ({:.0} s), kept",
                done.wall_seconds
            ));
            lines.extend(done.lines.iter().cloned());
            continue;
        }
        if progress != Progress::Hidden {
            eprintln!("mefsim: reproduce all: {name}");
        }
        let start = std::time::Instant::now();
        let figure_lines = reproduce(figure, &out.join(name), quick, set, progress)?;
        let wall_seconds = start.elapsed().as_secs_f64();
        lines.extend(figure_lines.iter().cloned());
        job.figures.insert(
            name.to_string(),
            FigureRecord {
                wall_seconds,
                lines: figure_lines,
            },
        );
        write_record(&record_path, &job)?;
        write_page(out, &job)?;
    }
    write_page(out, &job)?;
    let total: f64 = job.figures.values().map(|f| f.wall_seconds).sum();
    lines.push(format!(
        "reproduce all: {} figures, {total:.0} s of figure time -> {}/README.md",
        job.figures.len(),
        out.display()
    ));
    Ok(lines)
}

/// The record of `path`, or a new one; refused when it holds other options.
fn read_record(path: &Path, quick: bool, set: &[String]) -> Result<JobRecord, StudyError> {
    let fresh = JobRecord {
        quick,
        set: set.to_vec(),
        figures: BTreeMap::new(),
    };
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(fresh),
        Err(source) => {
            return Err(StudyError::Unreadable {
                path: path.to_path_buf(),
                source,
            })
        }
    };
    let job: JobRecord = serde_json::from_str(&text).map_err(|e| StudyError::InputFile {
        path: path.to_path_buf(),
        message: format!("not a reproduce-all record ({e}); remove it or use another --out"),
    })?;
    if job.quick != quick || job.set != set {
        let opts = |q: bool, s: &[String]| {
            format!(
                "{}{}",
                if q { "--quick" } else { "full resolution" },
                s.iter().map(|x| format!(" --set {x}")).collect::<String>()
            )
        };
        return Err(StudyError::InputFile {
            path: path.to_path_buf(),
            message: format!(
                "this folder holds `reproduce all` with {}, not {}: use another --out (one page never mixes resolutions)",
                opts(job.quick, &job.set),
                opts(quick, set)
            ),
        });
    }
    Ok(job)
}

fn write_record(path: &Path, job: &JobRecord) -> Result<(), StudyError> {
    let text = serde_json::to_string_pretty(job)
        .map_err(|e| StudyError::output(path, std::io::Error::other(e)))?;
    atomic_write(path, (text + "\n").as_bytes()).map_err(|e| StudyError::output(path, e))
}

/// The distinct resolutions of the runs under `dir` (their summary.json: EP nodes, scheme and
/// Δt, and for adaptive steps the longest allowed), e.g. "113958 nodes, sbdf2 Δt 0.025"; runs of one scheme and Δt on meshes of several
/// sizes (a sweep's aligned meshes) as a node range, "28630–28904 nodes (441 runs), …";
/// `none` where no run summary is found.
fn resolution(dir: &Path, none: &str) -> String {
    // (scheme and Δt, or "quasi-static") → (fewest nodes, most nodes, runs), in first-seen order.
    let mut found: Vec<(String, u64, u64, usize)> = Vec::new();
    for summary in summaries(dir, 3) {
        let Ok(text) = std::fs::read_to_string(&summary) else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        let Some(n) = v["mesh"]["nodes"].as_u64() else {
            continue;
        };
        let adaptive = v["time"]["adaptive"]["max_dt"]
            .as_f64()
            .map_or(String::new(), |m| format!(", adaptive up to {m}"));
        let time = match (v["time"]["scheme"].as_str(), v["time"]["dt"].as_f64()) {
            (Some(scheme), Some(dt)) => format!("{scheme} Δt {dt}{adaptive}"),
            (None, Some(dt)) => format!("Δt {dt}"),
            _ => "quasi-static".to_string(),
        };
        match found.iter_mut().find(|f| f.0 == time) {
            Some(f) => {
                f.1 = f.1.min(n);
                f.2 = f.2.max(n);
                f.3 += 1;
            }
            None => found.push((time, n, n, 1)),
        }
    }
    if found.is_empty() {
        return none.into();
    }
    let line = |(time, lo, hi, runs): &(String, u64, u64, usize)| {
        let nodes = if lo == hi {
            format!("{lo} nodes")
        } else {
            format!("{lo}–{hi} nodes ({runs} runs)")
        };
        match time.as_str() {
            "quasi-static" => format!("{nodes} (quasi-static)"),
            t => format!("{nodes}, {t}"),
        }
    };
    found.iter().map(line).collect::<Vec<_>>().join("; ")
}

/// summary.json files under `dir`, at most `depth` folders down (checkpoints and inputs
/// skipped).
fn summaries(dir: &Path, depth: usize) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() && depth > 0 {
            let skip = p
                .file_name()
                .is_some_and(|n| n == "checkpoints" || n == "inputs" || n == "vtu");
            if !skip {
                out.extend(summaries(&p, depth - 1));
            }
        } else if p.file_name().is_some_and(|n| n == "summary.json") {
            out.push(p);
        }
    }
    out
}

/// `DIR/README.md`: the table of figures and each figure embedded.
fn write_page(out: &Path, job: &JobRecord) -> Result<(), StudyError> {
    let mut md = String::from("# The paper's figures\n\n");
    let _ = writeln!(
        md,
        "`mefsim reproduce all{}{}`: Cherubini, Filippi, Gizzi and Ruiz-Baier, stress-assisted diffusion in cardiac tissue, Figures 2a–6. Each figure's folder holds its runs and its report.\n",
        if job.quick { " --quick" } else { "" },
        job.set.iter().map(|s| format!(" --set {s}")).collect::<String>()
    );
    md.push_str("| figure | resolution | accuracy | wall (s) | report |\n|---|---|---|---:|---|\n");
    for (_, name, title) in FIGURES {
        let wall = job
            .figures
            .get(name)
            .map_or("not yet".to_string(), |f| format!("{:.0}", f.wall_seconds));
        let _ = writeln!(
            md,
            "| {name}: {title} | {} | {} | {wall} | [{name}.md]({name}/{name}.md) |",
            resolution(
                &out.join(name),
                if name == "fig2a" {
                    "no runs (a grid of closed-form values)"
                } else {
                    "no run summaries found"
                }
            ),
            accuracy(name, job.quick)
        );
    }
    let total: f64 = job.figures.values().map(|f| f.wall_seconds).sum();
    let _ = writeln!(md, "\nFigure time in all: {total:.0} s.\n");
    for (_, name, title) in FIGURES {
        if job.figures.contains_key(name) {
            let _ = writeln!(md, "## {name}: {title}\n\n![{name}]({name}/{name}.png)\n");
        }
    }
    let path = out.join("README.md");
    atomic_write(&path, md.as_bytes()).map_err(|e| StudyError::output(&path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder's record is refused for other options and accepted for the same ones.
    #[test]
    fn a_record_of_other_options_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("all.json");
        let job = JobRecord {
            quick: true,
            set: vec!["mesh.h=3".into()],
            figures: BTreeMap::new(),
        };
        write_record(&path, &job).unwrap();
        assert_eq!(read_record(&path, true, &["mesh.h=3".into()]).unwrap(), job);
        let e = read_record(&path, false, &["mesh.h=3".into()]).unwrap_err();
        assert!(
            e.to_string()
                .contains("--quick --set mesh.h=3, not full resolution"),
            "{e}"
        );
        assert!(read_record(&path, true, &[]).is_err());
        std::fs::write(&path, "{").unwrap();
        assert!(read_record(&path, true, &[])
            .unwrap_err()
            .to_string()
            .contains("not a reproduce-all record"));
    }

    /// The space still needed counts every figure not done with its measured size, a figure
    /// recorded without its picture as not done, and an interrupted figure less what its
    /// folder holds.
    #[test]
    fn the_space_still_needed_leaves_out_what_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let fresh = JobRecord {
            quick: true,
            set: Vec::new(),
            figures: BTreeMap::new(),
        };
        let all: u64 = FIGURE_BYTES.iter().map(|f| f.2).sum();
        assert_eq!(remaining_bytes(tmp.path(), &fresh, true), all);
        let mut job = fresh.clone();
        let done = FigureRecord {
            wall_seconds: 1.0,
            lines: Vec::new(),
        };
        job.figures.insert("fig6".into(), done);
        // Recorded, but its picture is gone: made again, so still needed.
        assert_eq!(remaining_bytes(tmp.path(), &job, true), all);
        std::fs::create_dir_all(tmp.path().join("fig6")).unwrap();
        std::fs::write(tmp.path().join("fig6/fig6.png"), b"png").unwrap();
        let fig6 = FIGURE_BYTES[6].2;
        assert_eq!(remaining_bytes(tmp.path(), &job, true), all - fig6);
        // fig2c interrupted after 1000 bytes in a nested folder.
        std::fs::create_dir_all(tmp.path().join("fig2c/points/0")).unwrap();
        std::fs::write(
            tmp.path().join("fig2c/points/0/probes.csv"),
            vec![0u8; 1000],
        )
        .unwrap();
        assert_eq!(remaining_bytes(tmp.path(), &job, true), all - fig6 - 1000);
    }

    /// The resolution column lists the distinct scheme and Δt of the runs found, with their
    /// node count or, for several meshes, its range and the number of runs.
    #[test]
    fn the_resolution_is_read_from_the_runs() {
        let tmp = tempfile::tempdir().unwrap();
        assert_eq!(resolution(tmp.path(), "none"), "none");
        for (run, nodes, scheme, dt) in [
            ("a", 10, "sbdf2", 0.01),
            ("b", 10, "sbdf2", 0.01),
            ("c", 20, "semi-implicit", 0.02),
            ("d", 30, "semi-implicit", 0.02),
        ] {
            let d = tmp.path().join(run);
            std::fs::create_dir_all(&d).unwrap();
            let v =
                serde_json::json!({"mesh": {"nodes": nodes}, "time": {"dt": dt, "scheme": scheme}});
            std::fs::write(d.join("summary.json"), v.to_string()).unwrap();
        }
        let d = tmp.path().join("e");
        std::fs::create_dir_all(&d).unwrap();
        let v = serde_json::json!({"mesh": {"nodes": 5}});
        std::fs::write(d.join("summary.json"), v.to_string()).unwrap();
        assert_eq!(
            resolution(tmp.path(), "none"),
            "10 nodes, sbdf2 Δt 0.01; 20–30 nodes (2 runs), semi-implicit Δt 0.02; 5 nodes (quasi-static)"
        );
    }
}
