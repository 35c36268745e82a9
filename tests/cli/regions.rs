//! Regions from the command line: bad `[[region]]` input is refused with the key and exit 2,
//! and a Gmsh physical surface makes a non-conducting scar.

use crate::common::{assert_refused, run_text, scenario, stderr};

/// Goal: each bad region is refused with exit 2, the region's index and name and what is
/// wrong, and nothing written: (the text appended to the quick-start scenario, or a whole
/// scenario, the expected message part).
#[test]
fn bad_region_input_is_refused_with_the_key_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    // The paper's scheme at Δt = 0.01, for the stability messages of docs/bad-input.md.
    let base = std::fs::read_to_string(scenario("target-pattern-rest.toml"))
        .unwrap()
        .replace("scheme = \"cnab\"\ndt = 0.02", "dt = 0.01");
    assert!(base.contains("dt = 0.01") && !base.contains("[[region]]"));
    let with = |extra: &str| format!("{base}\n{extra}\n");
    let disc = "geometry = { shape = \"disc\", center = [50.0, 50.0], radius = 10.0 }";
    let scar_file = format!(
        "{}/scenarios/meshes/scar-slab.msh",
        env!("CARGO_MANIFEST_DIR")
    );
    let on_file = |region: &str| {
        format!(
            "[mesh]\nfile = \"{scar_file}\"\n[time]\ndt = 0.02\nt_end = 10.0\n\
             [[stimulus]]\nkind = \"initial\"\nvariable = \"V\"\nvalue = 1.0\n\
             region = {{ shape = \"disc\", center = [10.0, 10.0], radius = 3.0 }}\n{region}"
        )
    };
    let cases: Vec<(String, &str)> = vec![
        (with("[[region]]\nname = \"a\""), "region 0 (`a`) needs a geometry"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\nphysical = 2")), "has both a geometry and a physical surface"),
        (with("[[region]]\nname = \"a\"\ngeometry = { shape = \"disc\", center = [50.0, 50.0], radius = 0.0 }"), "the disc needs a finite center and a radius > 0"),
        (with("[[region]]\nname = \"a\"\ngeometry = { shape = \"polygon\", points = [[0.0, 0.0], [1.0, 1.0]] }"), "the polygon needs at least 3 finite vertices, it has 2"),
        (with("[[region]]\nname = \"a\"\ngeometry = { shape = \"polygon\", points = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]] }"), "the polygon has zero area"),
        (with("[[region]]\nname = \"a\"\ngeometry = { shape = \"ellipse\" }"), "unknown value `ellipse`, expected one of `disc`, `rectangle`, `polygon`"),
        (with(&format!("[[region]]\nname = \"a\"\nkind = \"non-conducting\"\n{disc}\n[region.diffusion]\nd0 = 2.0")), "is non-conducting: it has no kinetics or diffusion to override"),
        (with("[[region]]\nname = \"a\"\nphysical = \"scar\""), "names a physical surface, but the mesh is generated"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[[region]]\nname = \"a\"\n{disc}")), "regions 0 and 1 are both named `a`"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[region.electro]\na = 2.0")), "region 0 (`a`): electro.a = 2 is invalid"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[region.electro]\nalpha = 2.0")), "unknown key `alpha` (valid keys: k, a, b, epsilon, mu1, mu2, epsilon0, k_ta, v_switch, parameters)"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[region.diffusion]\nsigma_l = 2.0")), "region 0 (`a`): diffusion.sigma_l is the diffusivity along or across the fibres: it needs a fibre field"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[region.electro]\nepsilon0 = 25.0")), "region 0 (`a`): time.dt = 0.01 exceeds the stability bound"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[region.mechanics]\nc1 = 2.0")), "region 0 (`a`) sets [region.mechanics], but a scenario.model = \"electrophysiology\" run has no mechanics"),
        (with(&format!("[[region]]\nname = \"a\"\n{disc}\n[region.mechanics]\nc3 = 2.0")), "unknown key `c3`; did you mean `c1`? (valid keys: c1, c2, a_f, b_f, contractile)"),
        (with("[[region]]\nname = \"far\"\ngeometry = { shape = \"disc\", center = [900.0, 900.0], radius = 10.0 }"), "region.0 (`far`): the region holds no element"),
        (
            with(&format!("[[region]]\nname = \"a\"\n{disc}\n[[region]]\nname = \"b\"\ngeometry = {{ shape = \"rectangle\", min = [45.0, 45.0], max = [70.0, 70.0] }}")),
            "region.1 (`b`): element",
        ),
        (
            with("[[region]]\nname = \"hole\"\nkind = \"non-conducting\"\ngeometry = { shape = \"disc\", center = [125.0, 150.0], radius = 10.0 }"),
            "probe `Y0` at [125.0, 150.0] lies outside the mesh",
        ),
        (on_file("[[region]]\nname = \"a\"\nphysical = \"fibrosis\""), "no physical surface is named \"fibrosis\": the file's triangles carry the physical tags 1 (\"tissue\"), 2 (\"scar\")"),
        (on_file("[[region]]\nname = \"a\"\nphysical = 7"), "no triangle has the physical tag 7"),
        (
            on_file("[[region]]\nname = \"everything\"\nkind = \"non-conducting\"\ngeometry = { shape = \"rectangle\", min = [-1.0, -1.0], max = [101.0, 101.0] }"),
            "region.0 (`everything`): the tissue without the non-conducting regions is not a mesh: mesh has no triangles",
        ),
        (
            on_file("[[region]]\nname = \"a\"\nphysical = \"scar\"\n[[region]]\nname = \"b\"\ngeometry = { shape = \"disc\", center = [50.0, 50.0], radius = 3.0 }"),
            "regions may not overlap",
        ),
    ];
    let mechanics = std::fs::read_to_string(scenario("uniaxial-stretch.toml")).unwrap();
    let in_mechanics = |region: &str| {
        format!("{mechanics}\n[[region]]\nname = \"a\"\ngeometry = {{ shape = \"disc\", center = [125.0, 125.0], radius = 20.0 }}\n{region}\n")
    };
    let coupled = std::fs::read_to_string(scenario("scar-electromechanics.toml")).unwrap();
    let cases = cases.into_iter().chain([
        (in_mechanics(""), "region 0 (`a`) changes nothing in a scenario.model = \"mechanics\" run: give it [region.mechanics]"),
        (in_mechanics("[region.electro]\na = 0.2"), "region 0 (`a`): `electro` acts on the excitable tissue, which a scenario.model = \"mechanics\" run has none of"),
        (in_mechanics("[region.diffusion]\nd0 = 2.0"), "region 0 (`a`): `diffusion` acts on the excitable tissue, which a scenario.model = \"mechanics\" run has none of"),
        (in_mechanics("kind = \"non-conducting\""), "region 0 (`a`): `kind` acts on the excitable tissue"),
        (in_mechanics("[region.mechanics]\nc1 = 0.0"), "region 0 (`a`): mechanics.c1 = 0 must be > 0"),
        (in_mechanics("[region.mechanics]\ncontractile = 1"), "invalid type: integer `1`, expected a boolean"),
        (coupled.replace("mechanics = { c1 = 30.0, c2 = 10.0 }", "mechanics = { c1 = 30.0, a_f = -2.0 }"), "region 0 (`scar`): mechanics.a_f = -2 must be >= 0"),
    ]);
    for (k, (text, want)) in cases.into_iter().enumerate() {
        assert_refused(tmp.path(), &format!("case{k}"), &text, want);
    }
}

/// The bundled scar scenario checks, and its summary and VTU carry the regions.
#[test]
fn a_physical_surface_makes_a_scar() {
    let tmp = tempfile::tempdir().unwrap();
    let (o, out) = run_text(
        tmp.path(),
        "scar",
        &std::fs::read_to_string(scenario("scar-reentry.toml"))
            .unwrap()
            .replace(
                "file = \"meshes/scar-slab.msh\"",
                &format!(
                    "file = \"{}/scenarios/meshes/scar-slab.msh\"",
                    env!("CARGO_MANIFEST_DIR")
                ),
            ),
        &[
            "--set",
            "time.t_end=64",
            "--set",
            "time.dt=0.02",
            "--set",
            "output.png_every=0",
            "--set",
            "output.vtu_every=0",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let regions = summary["regions"]
        .as_array()
        .expect("regions in summary.json");
    assert_eq!(regions[1]["name"], "scar");
    assert_eq!(regions[1]["kind"], "non-conducting");
    assert_eq!(regions[1]["nodes"], 0, "a scar has no excitable nodes");
    // The excitable area is the square less the disc of radius 10, and the scar's area (of
    // the elements removed) the disc, both to the polygonal circle (lc = 1: within 1).
    let area = regions[0]["area"].as_f64().unwrap();
    let disc = std::f64::consts::PI * 100.0;
    assert!(
        (area - (1e4 - disc)).abs() < 1.0,
        "tissue area {area} vs {}",
        1e4 - disc
    );
    let scar = regions[1]["area"].as_f64().unwrap();
    assert!((scar - disc).abs() < 1.0, "scar area {scar} vs {disc}");
    assert!((area + scar - 1e4).abs() < 1e-9, "the two cover the slab");
    assert!(regions[1]["elements"].as_u64().unwrap() > 0);
    let vtu = std::fs::read_to_string(out.join("vtu/state_00000000.vtu")).unwrap();
    assert!(vtu.contains("Name=\"region\""));
}
