//! `[maps]` as a user runs it: the files a run with maps writes and what they hold, the probe
//! traces, and bad maps input (exit 2).

use crate::common::{assert_refused, mefsim, run_text, scenario, stderr};
use serde_json::Value;

/// The resting target pattern at h = 2.5, Δt = 0.02 from a disc of radius 10, maps on.
fn target_pattern(extra: &str) -> String {
    let base = std::fs::read_to_string(scenario("target-pattern-rest.toml")).unwrap();
    format!(
        "{}\n[maps]\nenabled = true\n{extra}",
        base.replace("h = 1.0", "h = 2.5")
            .replace("dt = 0.01", "dt = 0.02")
            .replace("radius = 5.0", "radius = 10.0")
    )
}

/// Goal: a run with maps writes the series, the tables, the pictures and the summary section,
/// consistent with each other and with the activation tracker.
/// * maps.pvd lists one file per recorded beat, each present;
/// * maps.csv has one row per beat with the summary's statistics; cv_histogram.csv 41 rows per
///   beat (40 bins and the faster nodes), their counts adding up to the nodes with a speed;
/// * every node activates once in the resting target pattern; at each probe the map's
///   activation time (P1 of the nodal times) is within 0.5 time units of the probe's own (the
///   crossing of the interpolated V): the two differ by the interpolation of a front 1.5 time
///   units wide over elements of size 2.5;
/// * png/maps/ holds the activation, CV and APD pictures, png/probes.png the traces.
#[test]
fn a_run_with_maps_writes_consistent_maps() {
    let tmp = tempfile::tempdir().unwrap();
    let (o, out) = run_text(tmp.path(), "tp", &target_pattern(""), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let maps = &summary["maps"];
    let beats = maps["beats"].as_array().unwrap();
    assert_eq!(beats.len(), 1, "{maps}");
    assert_eq!(maps["apd_field"], "apd90");
    let nodes = summary["mesh"]["nodes"].as_u64().unwrap();
    assert_eq!(beats[0]["activated_nodes"].as_u64(), Some(nodes));
    let pvd = std::fs::read_to_string(out.join("maps.pvd")).unwrap();
    assert!(pvd.contains("file=\"maps/beat_001.vtu\""), "{pvd}");
    let vtu = std::fs::read_to_string(out.join("maps/beat_001.vtu")).unwrap();
    for name in [
        "activation_time",
        "repolarisation_time",
        "apd90",
        "diastolic_interval",
        "cv_vector",
        "cv_speed",
    ] {
        assert!(vtu.contains(&format!("Name=\"{name}\"")), "{name}");
    }
    let csv = std::fs::read_to_string(out.join("maps.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(row[1], nodes.to_string());
    let hist = std::fs::read_to_string(out.join("cv_histogram.csv")).unwrap();
    let counts: Vec<u64> = hist
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(counts.len(), 41);
    assert_eq!(
        counts.iter().sum::<u64>(),
        beats[0]["cv_speed"]["count"].as_u64().unwrap()
    );
    for (name, probe) in maps["probes"].as_object().unwrap() {
        let mapped = probe[0]["activation_time"].as_f64().unwrap();
        let tracked = summary["probes"][name]["activation_time"].as_f64().unwrap();
        assert!(
            (mapped - tracked).abs() < 0.5,
            "{name}: {mapped} against {tracked}"
        );
    }
    for png in [
        "png/maps/activation_beat1.png",
        "png/maps/cv_beat1.png",
        "png/maps/apd90_beat1.png",
        "png/probes.png",
    ] {
        assert!(out.join(png).is_file(), "{png}");
    }
}

/// Goal: every bad `[maps]` input is refused before anything is written, naming the key
/// (docs/bad-input.md).
#[test]
fn bad_maps_input_is_refused_with_the_key_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        (
            "repolarisation = 1.2",
            "maps.repolarisation = 1.2 must lie in (0, 1)",
        ),
        (
            "repolarisation = 0.0",
            "maps.repolarisation = 0 must lie in (0, 1)",
        ),
        ("max_beats = 0", "maps.max_beats = 0 must lie in 1..=1000"),
        (
            "isochrones = -5.0",
            "maps.isochrones = -5 is invalid: must be >= 0",
        ),
        ("cv_arrows = 100", "maps.cv_arrows = 100 must lie in 0..=80"),
        (
            "isochrone = 5.0",
            "unknown key `isochrone`; did you mean `isochrones`?",
        ),
    ];
    for (k, (line, want)) in cases.into_iter().enumerate() {
        assert_refused(tmp.path(), &format!("case{k}"), &target_pattern(line), want);
    }
    let mechanics = std::fs::read_to_string(scenario("uniaxial-stretch.toml")).unwrap();
    assert_refused(
        tmp.path(),
        "mechanics",
        &format!("{mechanics}\n[maps]\nenabled = true\n"),
        "maps.enabled = true: a scenario.model = \"mechanics\" run has no electrophysiology to map",
    );
}

/// Goal: maps are off by default and `--set maps.enabled=true` turns them on; a run that
/// replaces one with maps (`--force`) leaves none of the old maps behind.
#[test]
fn maps_are_off_by_default() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("target-pattern-rest.toml");
    let out = tmp.path().join("off");
    let base = [
        "run",
        sc.as_str(),
        "-q",
        "--set",
        "mesh.h=10",
        "--set",
        "time.t_end=5",
        "--out",
    ];
    let mut args = base.to_vec();
    args.push(out.to_str().unwrap());
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("maps.pvd").exists() && !out.join("maps").exists());
    let on = tmp.path().join("on");
    let mut args = base.to_vec();
    args.extend([on.to_str().unwrap(), "--set", "maps.enabled=true"]);
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(on.join("maps.pvd").is_file());
    let mut args = base.to_vec();
    args.extend([on.to_str().unwrap(), "--force"]);
    let o = mefsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    for stale in [
        "maps.pvd",
        "maps.csv",
        "cv_histogram.csv",
        "maps",
        "png/maps",
    ] {
        assert!(!on.join(stale).exists(), "{stale} outlived its run");
    }
}
