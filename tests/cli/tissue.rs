//! Fibred tissue from the command line: the fibre sources agree, bad fibre input is refused
//! with the key and exit 2, `mefsim ellipticity` covers the law of fibred tissue, and
//! isotropic fibres with one region reproduce the bundled scenarios bit for bit.

use crate::common::{
    assert_refused, mefsim, run_text, scenario, stderr, strip_wall_clock,
    summary_lines_without_wall_clock, write,
};
use mefsim::io::config::Scenario;
use mefsim::mesh::unstructured_rectangle;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// A small target pattern on the mesh of `mesh.file`, with fibres from `fibres` (the body of
/// `[fibres]`) and σ_l = 2, σ_t = 0.5.
fn fibred(fibres: &str) -> String {
    format!(
        "[mesh]\nfile = \"slab.msh\"\n[diffusion]\nsigma_l = 2.0\nsigma_t = 0.5\n\
         [fibres]\n{fibres}\n[time]\ndt = 0.02\nt_end = 12.0\n\
         [[stimulus]]\nkind = \"initial\"\nvariable = \"V\"\nvalue = 1.0\n\
         region = {{ shape = \"disc\", center = [20.0, 15.0], radius = 3.0 }}\n\
         [[probe]]\nname = \"A\"\nposition = [30.0, 20.0]\n\
         [output]\nvtu_every = 0.0\npng_every = 0.0\nprobe_every = 0.5\n"
    )
}

/// Writes the generator's 40 × 30 slab (h = 1.5) as a Gmsh 2.2 file with an `$ElementData`
/// and a `$NodeData` view of the angle 30° everywhere; returns the number of triangles.
fn write_slab(dir: &Path) -> usize {
    let mesh = unstructured_rectangle(40.0, 30.0, 1.5).unwrap();
    let mut t = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n");
    writeln!(t, "$Nodes\n{}", mesh.n_nodes()).unwrap();
    for (i, p) in mesh.points.iter().enumerate() {
        writeln!(t, "{} {:.17e} {:.17e} 0", i + 1, p[0], p[1]).unwrap();
    }
    writeln!(t, "$EndNodes\n$Elements\n{}", mesh.n_triangles()).unwrap();
    for (k, tri) in mesh.triangles.iter().enumerate() {
        writeln!(
            t,
            "{} 2 2 10 1 {} {} {}",
            k + 1,
            tri[0] + 1,
            tri[1] + 1,
            tri[2] + 1
        )
        .unwrap();
    }
    t.push_str("$EndElements\n");
    let view = |section: &str, name: &str, n: usize| {
        let mut v = format!("${section}\n1\n\"{name}\"\n1\n0.0\n3\n0\n1\n{n}\n");
        for k in 1..=n {
            writeln!(v, "{k} 30").unwrap();
        }
        v + &format!("$End{section}\n")
    };
    t += &view("ElementData", "angle_elements", mesh.n_triangles());
    t += &view("NodeData", "angle_nodes", mesh.n_nodes());
    std::fs::write(dir.join("slab.msh"), t).unwrap();
    mesh.n_triangles()
}

fn run_in(dir: &Path, name: &str, text: &str) -> (String, String) {
    let (o, out) = run_text(dir, name, text, &[]);
    assert!(o.status.success(), "{name}: {}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    (
        std::fs::read_to_string(out.join("probes.csv")).unwrap(),
        summary_lines_without_wall_clock(&summary)
            .into_iter()
            // The lines that name the scenario, its file and its fibre source.
            .filter(|l| {
                !["slab", "\"name\"", "\"scenario\"", "fibres"]
                    .iter()
                    .any(|k| l.contains(k))
            })
            .collect::<Vec<_>>()
            .join("\n"),
    )
}

/// A constant angle, an `$ElementData` view and a CSV with one sample give the same unit
/// fibres bit for bit (each is normalised from the same cos/sin), so the same run; the
/// `$NodeData` view averages three equal structure tensors and agrees to round-off.
#[test]
fn fibre_sources_agree() {
    let tmp = tempfile::tempdir().unwrap();
    write_slab(tmp.path());
    write(tmp.path(), "one.csv", "x,y,angle\n5.0,5.0,30\n");
    let constant = run_in(
        tmp.path(),
        "constant",
        &fibred("source = \"constant\"\nangle = 30.0"),
    );
    let elements = run_in(
        tmp.path(),
        "elements",
        &fibred("source = \"mesh-data\"\nfield = \"angle_elements\""),
    );
    let csv = run_in(
        tmp.path(),
        "csv",
        &fibred("source = \"csv\"\nfile = \"one.csv\""),
    );
    assert_eq!(constant, elements, "constant vs $ElementData");
    assert_eq!(constant, csv, "constant vs CSV");
    let nodes = run_in(
        tmp.path(),
        "nodes",
        &fibred("source = \"mesh-data\"\nfield = \"angle_nodes\""),
    );
    let values = |csv: &str| -> Vec<f64> {
        csv.lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (a, b) = (values(&constant.0), values(&nodes.0));
    assert_eq!(a.len(), b.len());
    // Round-off of the principal direction of the mean structure tensor (~1e-16), grown by
    // 600 steps of an excitable front: observed well below 1e-9.
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9,
        "constant vs $NodeData: largest probe difference {worst:e}"
    );
    // The fibre field is in the VTU and its picture is drawn.
    let out = tmp.path().join("constant");
    let vtu = std::fs::read_to_string(out.join("vtu/state_00000000.vtu")).unwrap();
    assert!(vtu.contains("Name=\"fibre\""), "fibre cell data");
    assert!(out.join("png/fibres.png").is_file());
}

/// Goal: each bad fibre input is refused with exit 2, its key or file and what is wrong, and
/// nothing written: (the scenario with the `[fibres]` body or a replacement, the expected
/// message part).
#[test]
fn bad_fibre_input_is_refused_with_the_key_and_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    write_slab(tmp.path());
    write_unusable_views(tmp.path());
    write(tmp.path(), "bad.csv", "x,y,angle\n1,2,30\n3,4,x\n");
    // The quick-start scenario (it has no [diffusion] or [fibres] section) with sections added.
    let base = std::fs::read_to_string(scenario("target-pattern-rest.toml")).unwrap();
    assert!(!base.contains("[diffusion]") && !base.contains("[fibres]"));
    let with = |extra: &str| format!("{base}\n{extra}\n");
    let cases: Vec<(String, &str)> = vec![
        (with("[fibres]\nsource = \"constant\""), "fibres.source = \"constant\" needs fibres.angle"),
        (with("[fibres]\nsource = \"rotation\"\naxis = \"y\""), "needs fibres.angles"),
        (with("[fibres]\nsource = \"constant\"\nangle = 10.0\nfile = \"f.csv\""), "fibres.file has no effect with fibres.source = \"constant\""),
        (with("[fibres]\nangle = 10.0"), "(set fibres.source)"),
        (with("[fibres]\nsource = \"helix\""), "unknown value `helix`, expected one of `none`, `constant`"),
        (with("[fibres]\nsource = \"constant\"\nangle = nan"), "fibres.angle = NaN is not a finite number"),
        (with("[fibres]\nsource = \"constant\"\nangle = 1e9"), "more than 1e4"),
        (with("[fibres]\nsource = \"mesh-data\"\nfield = \"f\""), "set mesh.file"),
        (with("[fibres]\nsource = \"csv\"\nfile = \"nowhere.csv\""), "nowhere.csv: cannot read"),
        (with("[fibres]\nsource = \"csv\"\nfile = \"bad.csv\""), "bad.csv:3: column angle is `x`"),
        (with("[diffusion]\nsigma_l = 2.0"), "diffusion.sigma_l is the diffusivity along or across the fibres: it needs a fibre field"),
        (with("[diffusion]\ncombination = \"additive\""), "diffusion.combination says how the stress acts"),
        (
            with("[fibres]\nsource = \"constant\"\nangle = 0.0\n[diffusion]\nanisotropy = [2.0, 1.0, 0.0]"),
            "diffusion.anisotropy = [2.0, 1.0, 0.0] and [fibres] both give the base tensor",
        ),
        (
            with("[fibres]\nsource = \"constant\"\nangle = 0.0\n[diffusion]\nd0 = 2.0\nsigma_l = 2.0\nsigma_t = 1.0"),
            "diffusion.d0 = 2 has no effect",
        ),
        (
            with("[fibres]\nsource = \"constant\"\nangle = 0.0\n[diffusion]\nsigma_t = -1.0"),
            "diffusion.sigma_t = -1 is invalid: must be > 0",
        ),
    ];
    let mechanics = std::fs::read_to_string(scenario("uniaxial-stretch.toml")).unwrap()
        + "\n[fibres]\nsource = \"constant\"\nangle = 0.0\n";
    let coupled = std::fs::read_to_string(scenario("stretched-fibres.toml")).unwrap();
    let in_mechanics = |key: &str| coupled.replace("[mechanics]", &format!("[mechanics]\n{key}"));
    let file_cases: Vec<(String, &str)> = vec![
        (mechanics.clone(), "[fibres] would be ignored: a scenario.model = \"mechanics\" run reads fibres for the fibre reinforcement (mechanics.a_f) or the fibre active stress"),
        (
            in_mechanics("active_stress = \"fibre\"\nfibre = [0.0, 1.0]"),
            "mechanics.fibre = [0.0, 1.0] is the constant fibre of tissue without [fibres]; with a [fibres] field the mechanics follows the field",
        ),
        (in_mechanics("a_f = -1.0"), "mechanics.a_f = -1 must be >= 0"),
        (in_mechanics("b_f = 2.0"), "mechanics.b_f has no effect without mechanics.a_f"),
        (in_mechanics("a_f = 1.0\nb_f = -2.0"), "mechanics.b_f = -2 must be >= 0"),
        (
            fibred("source = \"mesh-data\"\nfield = \"missing\""),
            "no $NodeData or $ElementData view of that name (it has `angle_elements`, `angle_nodes`)",
        ),
    ];
    for (k, (text, want)) in cases.into_iter().chain(file_cases).enumerate() {
        assert_refused(tmp.path(), &format!("case{k}"), &text, want);
    }
    // Views that Gmsh allows and fibres cannot use, named with the line of their header.
    let views = std::fs::read_to_string(tmp.path().join("views.msh")).unwrap();
    let header_line = |name: &str| {
        let quoted = format!("\"{name}\"");
        // The name is the second line after the section's header.
        views.lines().position(|l| l == quoted).unwrap() - 1
    };
    let on_views = |field: &str| {
        fibred(&format!("source = \"mesh-data\"\nfield = \"{field}\""))
            .replace("slab.msh", "views.msh")
    };
    for (name, n) in [("pair", 2), ("tensor", 9)] {
        let want = format!(
            "view `{name}` (line {}) has {n} components per value: fibres need 1 (the angle in degrees) or 3 (a vector)",
            header_line(name)
        );
        assert_refused(
            tmp.path(),
            &format!("components{n}"),
            &on_views(name),
            &want,
        );
    }
    assert_refused(
        tmp.path(),
        "turning",
        &on_views("turning"),
        "has no fibre direction: the fibres at its vertices cancel (they turn by about 90 degrees across it)",
    );
}

/// Writes views.msh: the slab of [`write_slab`] with three views a fibre field cannot come
/// from: `pair` (2 components per element), `tensor` (9 components per element) and
/// `turning` (nodal angles 0°, 60° and 120° at the vertices of the first triangle, 0°
/// elsewhere: their mean structure tensor is isotropic there).
fn write_unusable_views(dir: &Path) {
    let mesh = unstructured_rectangle(40.0, 30.0, 1.5).unwrap();
    let view = |section: &str, name: &str, components: usize, rows: Vec<String>| {
        format!(
            "${section}\n1\n\"{name}\"\n1\n0.0\n3\n0\n{components}\n{}\n{}\n$End{section}\n",
            rows.len(),
            rows.join("\n")
        )
    };
    let elements = |values: &str| -> Vec<String> {
        (1..=mesh.n_triangles())
            .map(|k| format!("{k} {values}"))
            .collect()
    };
    let first = mesh.triangles[0];
    let turning = (0..mesh.n_nodes())
        .map(|i| {
            let angle = first.iter().position(|&v| v == i).map_or(0, |k| 60 * k);
            format!("{} {angle}", i + 1)
        })
        .collect();
    let slab = std::fs::read_to_string(dir.join("slab.msh")).unwrap();
    let text = slab
        + &view("ElementData", "pair", 2, elements("30 0"))
        + &view("ElementData", "tensor", 9, elements("1 0 0 0 1 0 0 0 1"))
        + &view("NodeData", "turning", 1, turning);
    std::fs::write(dir.join("views.msh"), text).unwrap();
}

/// Bad fibre data inside a mesh file: the view is named with its line and problem, exit 2.
#[test]
fn bad_fibre_views_name_the_line() {
    let tmp = tempfile::tempdir().unwrap();
    let n = write_slab(tmp.path());
    let msh = std::fs::read_to_string(tmp.path().join("slab.msh")).unwrap();
    let bad = msh.replacen(&format!("{n}\n1 30\n"), &format!("{n}\n1 30 7\n"), 1);
    std::fs::write(tmp.path().join("slab.msh"), &bad).unwrap();
    let p = write(
        tmp.path(),
        "s.toml",
        &fibred("source = \"mesh-data\"\nfield = \"angle_elements\""),
    );
    let o = mefsim(&["check", p.to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("fibres.field = \"angle_elements\": line")
            && e.contains("view `angle_elements`"),
        "{e}"
    );
    // A file mesh whose view is broken still runs when no fibres are read from it.
    let plain = fibred("source = \"constant\"\nangle = 0.0");
    let p = write(tmp.path(), "plain.toml", &plain);
    let o = mefsim(&["check", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Goal: `mefsim ellipticity` with σ_l = σ_t = D0 prints the paper's numbers; with a weak
/// across-fibre diffusivity along a compressive-like stress term the additive form loses
/// ellipticity where the multiplicative one (elliptic exactly where the paper's law is) keeps it;
/// a negative diffusivity is refused with exit 2 and the rule.
#[test]
fn ellipticity_covers_fibred_tissue() {
    let run = |args: &[&str]| {
        let mut all = vec!["ellipticity"];
        all.extend_from_slice(args);
        let o = mefsim(&all);
        assert!(o.status.success(), "{}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let ratio = |text: &str| {
        text.lines()
            .last()
            .unwrap()
            .rsplit(' ')
            .next()
            .unwrap()
            .to_string()
    };
    let paper = run(&["--d1", "-0.05", "--d2", "0.005"]);
    let same = run(&[
        "--d1",
        "-0.05",
        "--d2",
        "0.005",
        "--sigma-l",
        "1",
        "--sigma-t",
        "1",
        "--fibre-angle",
        "40",
    ]);
    assert_eq!(ratio(&paper), ratio(&same), "{paper}\n{same}");
    // q(s) = 1 − 0.1 s + 0.005 s² = 0.52 at s = 11.93: the paper's law is elliptic.
    let args = [
        "--d1",
        "-0.1",
        "--d2",
        "0.005",
        "--sigma-l",
        "1",
        "--sigma-t",
        "0.1",
        "--fibre-angle",
        "90",
    ];
    let mult = run(&args);
    assert!(mult.contains("\nelliptic"), "{mult}");
    let mut add = args.to_vec();
    add.extend(["--combination", "additive"]);
    let add = run(&add);
    assert!(add.contains("NOT elliptic"), "{add}");
    let o = mefsim(&["ellipticity", "--d1", "0", "--d2", "0", "--sigma-t", "-1"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("ellipticity: --sigma-l and --sigma-t must be > 0 and --fibre-angle finite"),
        "{e}"
    );
}

/// A bundled scenario without fibres or regions, as the reduction test runs it.
struct Bundled {
    /// The file in scenarios/.
    file: &'static str,
    /// The `--set` overrides of both runs (they make it short).
    overrides: &'static [&'static str],
    /// `--set` overrides of the run with the tissue only.
    tissue_only: &'static [&'static str],
    /// The `[fibres]` body of the isotropic fibres.
    fibres: &'static str,
    /// Whether the run with isotropic fibres and one region is bitwise the run without.
    bitwise: bool,
}

/// A fibre angle rotating across the body: with σ_l = σ_t any field must drop out.
const ROTATING: &str = "source = \"rotation\"\naxis = \"y\"\nangles = [-60.0, 60.0]";

/// The spiral under pacing, the load from t = 10 (σ varies in time), to t = 80.
const PACING: [&str; 5] = [
    "mesh.h=5",
    "time.dt=0.02",
    "time.t_end=80",
    "mechanics.mesh_h=25",
    "mechanics.boundary.1.start=10",
];

/// The bundled scenarios without `[fibres]` or `[[region]]` (all but uniaxial-stretch.toml,
/// which has no electrophysiology), shortened: coarse meshes and short times, every stimulus
/// inside the run. The coupled cases put the stress to work: (D1, D2) ≠ 0, the pacing load,
/// and the per-step fixed point with the fibre active stress, whose fibre is then the field's
/// (0°, the default `mechanics.fibre`). Two variants: the additive combination, and a D0 whose
/// square root squares to another number.
const BUNDLED: [Bundled; 10] = [
    Bundled {
        file: "target-pattern-rest.toml",
        overrides: &["mesh.h=5", "time.dt=0.02", "time.t_end=100"],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "spiral-s1s2.toml",
        overrides: &["mesh.h=5", "time.dt=0.02", "time.t_end=110", "tips.from=80"],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "spiral-cross-field.toml",
        overrides: &["mesh.h=5", "time.dt=0.02", "time.t_end=110", "tips.from=80"],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "spiral-fenton-karma.toml",
        overrides: &[
            "mesh.h=2",
            "stimulus.1.start=100",
            "time.t_end=110",
            "tips.every=0",
        ],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "target-pattern-stretched.toml",
        overrides: &[
            "mesh.align_to_diffusion=false",
            "mesh.h=5",
            "time.dt=0.02",
            "time.t_end=40",
            "mechanics.mesh_h=25",
            "diffusion.d1=0.05",
        ],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "spiral-stretched.toml",
        overrides: &[
            "mesh.h=5",
            "time.dt=0.02",
            "time.t_end=110",
            "mechanics.mesh_h=25",
            "diffusion.d1=0.05",
            "diffusion.d2=0.005",
            "tips.from=80",
        ],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "spiral-pacing.toml",
        overrides: &PACING,
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "target-pattern-stretched.toml",
        overrides: &[
            "mesh.align_to_diffusion=false",
            "mesh.size=[100.0, 100.0]",
            "mesh.h=5",
            "mechanics.mesh_h=20",
            "mechanics.boundary.1.value=20.0",
            "mechanics.pin.0.position=[0.0, 0.0]",
            "mechanics.active_stress=\"fibre\"",
            "stimulus.0.region.center=[50.0, 50.0]",
            "probe.0.position=[60.0, 50.0]",
            "probe.1.position=[85.0, 50.0]",
            "probe.2.position=[50.0, 62.0]",
            "probe.3.position=[50.0, 92.0]",
            "time.dt=0.05",
            "time.t_end=15.0",
            "diffusion.d1=0.02",
            "coupling.mode=\"fixed-point\"",
            "coupling.mechanics_every=0.05",
            "time.scheme=\"semi-implicit\"",
        ],
        tissue_only: &[],
        fibres: "source = \"constant\"\nangle = 0.0",
        bitwise: true,
    },
    Bundled {
        file: "spiral-pacing.toml",
        overrides: &PACING,
        tissue_only: &["diffusion.combination=\"additive\""],
        fibres: ROTATING,
        bitwise: true,
    },
    Bundled {
        file: "target-pattern-rest.toml",
        overrides: &[
            "mesh.h=5",
            "time.dt=0.02",
            "time.t_end=100",
            "diffusion.d0=2",
        ],
        tissue_only: &[],
        fibres: ROTATING,
        bitwise: false,
    },
];

/// `text` with isotropic fibres σ_l = σ_t = D0 and one `[[region]]` over the whole body that
/// overrides nothing. With both diffusivities given, the multiplicative combination takes no
/// D0 (a D0 ≠ 1 is refused as having no effect), so a `d0` line other than 1 is dropped.
fn with_isotropic_tissue(text: &str, d0: f64, size: [f64; 2], fibres: &str) -> String {
    let sigmas = format!("sigma_l = {d0:?}\nsigma_t = {d0:?}\n");
    let (mut out, mut section, mut found) = (String::new(), String::new(), false);
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            section = t.split('#').next().unwrap().trim().to_string();
        }
        if section == "[diffusion]" && t.starts_with("d0") && d0 != 1.0 {
            continue;
        }
        out += line;
        out.push('\n');
        if section == "[diffusion]" && t.starts_with('[') {
            out += &sigmas;
            found = true;
        }
    }
    if !found {
        out += &format!("\n[diffusion]\n{sigmas}");
    }
    out + &format!(
        "\n[fibres]\n{fibres}\n\n[[region]]\nname = \"body\"\n\
         geometry = {{ shape = \"rectangle\", min = [-1.0, -1.0], max = [{}, {}] }}\n",
        size[0] + 1.0,
        size[1] + 1.0
    )
}

/// The differences between the outputs of two runs: how many values were compared, how many
/// differ in any bit, and the largest difference relative to the scale of its quantity.
#[derive(Debug, Default)]
struct Difference {
    compared: usize,
    unequal: usize,
    worst: f64,
    at: String,
}

impl Difference {
    /// Records `a` against `b`, their difference relative to `scale`.
    fn number(&mut self, at: &str, a: f64, b: f64, scale: f64) {
        self.compared += 1;
        if a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) {
            return;
        }
        self.unequal += 1;
        let rel = (a - b).abs() / scale.max(f64::MIN_POSITIVE);
        if rel.is_nan() || rel > self.worst {
            self.worst = rel;
            self.at = format!("{at}: {a:e} vs {b:e}");
        }
    }

    /// Every number of `plain` against the same path of `tissue`, relative to its own
    /// magnitude, or within an array of numbers (a stress, a position) to the array's largest;
    /// every other value equal. Keys only in `tissue` are not visited.
    fn json(&mut self, at: &str, tissue: &Value, plain: &Value) {
        match (tissue, plain) {
            (Value::Number(a), Value::Number(b)) => {
                let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
                self.number(at, a, b, a.abs().max(b.abs()));
            }
            (Value::Object(a), Value::Object(b)) => {
                for (k, y) in b {
                    let x = a.get(k).unwrap_or_else(|| panic!("{at}.{k}: missing"));
                    self.json(&format!("{at}.{k}"), x, y);
                }
            }
            (Value::Array(a), Value::Array(b)) => {
                assert_eq!(a.len(), b.len(), "{at}: lengths");
                let numbers =
                    |v: &[Value]| -> Option<Vec<f64>> { v.iter().map(Value::as_f64).collect() };
                if let (Some(x), Some(y)) = (numbers(a), numbers(b)) {
                    let scale = x.iter().chain(&y).fold(0.0f64, |m, v| m.max(v.abs()));
                    for (i, (p, q)) in x.iter().zip(&y).enumerate() {
                        self.number(&format!("{at}[{i}]"), *p, *q, scale);
                    }
                } else {
                    for (i, (x, y)) in a.iter().zip(b).enumerate() {
                        self.json(&format!("{at}[{i}]"), x, y);
                    }
                }
            }
            _ => assert_eq!(tissue, plain, "{at}"),
        }
    }

    /// Every value of the CSV `plain` against `tissue`, relative to the largest magnitude of
    /// its column (V at rest, 1e-30, is compared at the scale of the upstroke); a field that
    /// is not a number must be the same text.
    fn csv(&mut self, name: &str, tissue: &str, plain: &str) {
        let rows = |t: &str| -> Vec<Vec<String>> {
            t.lines()
                .map(|l| l.split(',').map(|v| v.trim().to_string()).collect())
                .collect()
        };
        let (a, b) = (rows(tissue), rows(plain));
        assert_eq!(a.first(), b.first(), "{name}: header");
        assert_eq!(a.len(), b.len(), "{name}: rows");
        let columns = b.first().cloned().unwrap_or_default();
        let number = |v: &String| v.parse::<f64>().ok();
        let mut scale = vec![0.0f64; columns.len()];
        for row in b.iter().skip(1) {
            for (s, v) in scale.iter_mut().zip(row) {
                if let Some(v) = number(v).filter(|v| v.is_finite()) {
                    *s = s.max(v.abs());
                }
            }
        }
        for (i, (x, y)) in a.iter().zip(&b).enumerate().skip(1) {
            assert_eq!(x.len(), y.len(), "{name} line {}: width", i + 1);
            for (j, (p, q)) in x.iter().zip(y).enumerate() {
                let at = format!("{name} line {} {}", i + 1, columns[j]);
                match (number(p), number(q)) {
                    (Some(p), Some(q)) => self.number(&at, p, q, scale[j]),
                    _ => assert_eq!(p, q, "{at}"),
                }
            }
        }
    }
}

/// Goal: isotropic fibres (σ_l = σ_t = the scenario's D0) and one `[[region]]` over the
/// whole body that overrides nothing reproduce every bundled electrophysiology and
/// electromechanics scenario without fibres or regions bit for bit: probes.csv, coupling.csv,
/// tips.csv and every value of summary.json (less its wall-clock times; the tissue run adds
/// its `tissue`, `regions` and `mechanics_tissue` reports).
///
/// * Runs: each case of [`BUNDLED`] as it is and with that tissue, by the `mefsim` binary,
///   shortened by `--set` (the whole test about 40 s on 2 cores).
/// * Why bitwise: with σ_l = σ_t the fibre term (σ_l − σ_t) f⊗f is exactly zero whatever the
///   fibre, so D_t = D0 I and D_t^½ = √D0 I. For D0 = 1 both are I exactly, and
///   d = D_t^½ (I + D1 σ + D2 σσ) D_t^½ (or D_t + D0 (D1 σ + D2 σσ)) is summed in the order of
///   the paper's law, so it is the paper's d bit for bit under any stress. The Fenton–Karma
///   sheet's D0 = 0.025 has √D0 √D0 = D0 in floating point, and its run has no stress. The
///   region over everything gives every element and node the scenario's own law and kinetics.
/// * Round-off: a D0 whose square root does not square back to it (D0 = 2: √2 √2 = 2 +
///   4.4e-16) makes the tissue tensor one ulp off the paper's D0 I. That case is asserted
///   within 1e-12 relative (each value against the largest magnitude of its CSV column or
///   summary array): measured 3.4e-15 after 5,000 steps of the front, and the bound is still
///   far below the 3.6e-6 that a changed CG tolerance moves activation times by
///   (tests/regression).
#[test]
fn isotropic_fibres_and_one_region_reproduce_the_bundled_scenarios() {
    let tmp = tempfile::tempdir().unwrap();
    let quiet = ["output.vtu_every=0", "output.png_every=0"];
    for (k, case) in BUNDLED.iter().enumerate() {
        let text = std::fs::read_to_string(scenario(case.file)).unwrap();
        assert!(
            !text.contains("[fibres]") && !text.contains("[[region]]"),
            "{}",
            case.file
        );
        let overrides: Vec<String> = case
            .overrides
            .iter()
            .chain(&quiet)
            .map(|o| o.to_string())
            .collect();
        let s = Scenario::parse(&text, case.file, &overrides).unwrap_or_else(|e| panic!("{e}"));
        let tissue = with_isotropic_tissue(&text, s.diffusion.d0, s.mesh.size, case.fibres);
        // Both runs under one scenario name, each in a folder of its own; D0 is σ_l and σ_t
        // in the tissue run.
        let run = |which: &str, text: &str| {
            let dir = tmp.path().join(format!("{k}-{which}"));
            std::fs::create_dir(&dir).unwrap();
            let mut args = Vec::new();
            for o in &overrides {
                if which == "plain" || !o.starts_with("diffusion.d0=") {
                    args.extend(["--set", o.as_str()]);
                }
            }
            if which == "tissue" {
                for o in case.tissue_only {
                    args.extend(["--set", o]);
                }
            }
            let (o, out) = run_text(&dir, "case", text, &args);
            assert!(
                o.status.success(),
                "{} ({which}): {}",
                case.file,
                stderr(&o)
            );
            out
        };
        let (plain, fibred) = (run("plain", &text), run("tissue", &tissue));
        let mut d = Difference::default();
        let mut tables: Vec<String> = std::fs::read_dir(&plain)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".csv"))
            .collect();
        tables.sort();
        for name in &tables {
            let read = |dir: &Path| std::fs::read_to_string(dir.join(name)).unwrap();
            d.csv(name, &read(&fibred), &read(&plain));
        }
        let summary = |dir: &Path| -> Value {
            let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
            let mut v: Value = serde_json::from_str(&text).unwrap();
            strip_wall_clock(&mut v);
            v
        };
        let (a, b) = (summary(&fibred), summary(&plain));
        d.json("summary", &a, &b);
        for key in a.as_object().unwrap().keys() {
            assert!(
                b.get(key).is_some()
                    || ["tissue", "regions", "mechanics_tissue"].contains(&key.as_str()),
                "{}: summary.json has `{key}` only with the tissue",
                case.file
            );
        }
        // The region holds every element, the background none.
        assert_eq!(a["regions"][0]["elements"], 0, "{}", case.file);
        assert_eq!(
            a["regions"][1]["elements"], b["mesh"]["triangles"],
            "{}",
            case.file
        );
        let verdict = if d.unequal == 0 {
            "bitwise".to_string()
        } else {
            format!(
                "{} differ, the largest by {:.2e} relative ({})",
                d.unequal, d.worst, d.at
            )
        };
        println!(
            "{} {:?}: {} values of {} and summary.json: {verdict}",
            case.file,
            [case.overrides, case.tissue_only].concat(),
            d.compared,
            tables.join(", ")
        );
        if case.bitwise {
            assert_eq!(d.unequal, 0, "{}: {verdict}", case.file);
        } else {
            assert!(d.worst <= 1e-12, "{}: {verdict}", case.file);
        }
    }
}
