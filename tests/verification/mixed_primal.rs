//! Mixed-primal mechanics against physics and against Taylor–Hood.
//!
//! * An isotropic active tension Tₐ I in an exactly incompressible body is absorbed by the
//!   pressure (paper eq. 2.4): u and σ are unchanged and the P0 pressure shifts by Tₐ.
//! * The pacing snapshot (left clamped, right u = (50, 0), top/bottom free: the paper's pacing
//!   protocol at its peak) is not homogeneous; Taylor–Hood and mixed-primal differ there by
//!   discretisation error, and the difference shrinks under refinement (both converge to one
//!   limit; the table in docs/mixed-primal.md goes to h = 2.5 against a finer reference).
//! * Boundary data that leave the pressure undetermined or a rigid motion free are refused
//!   before any solve.

use mefsim::mesh::{side, unstructured_rectangle, Mesh, PointLocator};
use mefsim::solvers::mechanics::mixed_primal::{MixedPrimal, MixedPrimalParams, MixedPrimalSolver};
use mefsim::solvers::mechanics::Mechanics;
use mefsim::solvers::mechanics::{
    newton_linear_params, BcError, EdgeCondition, MechanicsBcs, MechanicsModel, TaylorHood,
    TaylorHoodSolver,
};
use mefsim::solvers::newton::NewtonParams;
use mefsim::solvers::DirectMethod;

fn pacing_peak() -> MechanicsBcs {
    MechanicsBcs::clamped_pull(50.0)
}

fn build(mesh: &Mesh, bcs: &MechanicsBcs, mixed: bool) -> Mechanics {
    build_with(mesh, bcs, MechanicsModel::default(), mixed)
}

/// The mechanics of `model` in either formulation (default Newton settings, LU for
/// mixed-primal, LDLᵀ for Taylor–Hood).
pub(crate) fn build_with(
    mesh: &Mesh,
    bcs: &MechanicsBcs,
    model: MechanicsModel,
    mixed: bool,
) -> Mechanics {
    let newton = NewtonParams::default();
    if mixed {
        let pb = MixedPrimal::new(mesh, bcs, MixedPrimalParams::default()).unwrap();
        Mechanics::MixedPrimal(
            MixedPrimalSolver::new(
                pb,
                model,
                newton,
                newton_linear_params(DirectMethod::StaticPivotLu),
            )
            .unwrap(),
        )
    } else {
        let pb = TaylorHood::new(mesh, bcs, &model).unwrap();
        Mechanics::TaylorHood(
            TaylorHoodSolver::new(pb, model, newton, newton_linear_params(DirectMethod::Ldlt))
                .unwrap(),
        )
    }
}

/// The equilibrium for the tension `ta` after `steps` load increments.
pub(crate) fn solve(m: &mut Mechanics, ta: &[f64], steps: usize) -> Vec<f64> {
    let mut x = m.reference_state();
    for k in 1..=steps {
        let (s0, s1) = ((k - 1) as f64 / steps as f64, k as f64 / steps as f64);
        m.solve_increment(&mut x, ta, (0.0, s0), (0.0, s1))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    x
}

#[test]
fn isotropic_active_tension_is_absorbed_by_the_pressure() {
    let mesh = unstructured_rectangle(250.0, 250.0, 25.0).unwrap();
    let bcs = pacing_peak();
    let mut m = build(&mesh, &bcs, true);
    let x0 = solve(&mut m, &vec![0.0; mesh.n_nodes()], 2);
    let ta = vec![3.0; mesh.n_nodes()];
    let x1 = solve(&mut m, &ta, 2);
    let Mechanics::MixedPrimal(mp) = &m else {
        unreachable!()
    };
    let (uo, po) = (
        mp.problem.displacement_offset(),
        mp.problem.pressure_offset(),
    );
    let scale = x0[uo..po].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    // Newton tolerance 1e-9 relative on the residual: the states agree to ~1e-9 of their size.
    for i in uo..po {
        assert!(
            (x1[i] - x0[i]).abs() < 1e-7 * scale,
            "u dof {i}: {} vs {}",
            x1[i],
            x0[i]
        );
    }
    for i in po..x0.len() {
        assert!(
            (x1[i] - x0[i] - 3.0).abs() < 1e-6,
            "p dof {i}: {} vs {} + 3",
            x1[i],
            x0[i]
        );
    }
    for t in [0, mesh.n_triangles() / 2] {
        let a = m
            .point_stress(&x0, &vec![0.0; mesh.n_nodes()], t, [0.2, 0.3, 0.5])
            .unwrap();
        let b = m.point_stress(&x1, &ta, t, [0.2, 0.3, 0.5]).unwrap();
        assert!((a.cauchy - b.cauchy).norm() < 1e-6 * a.cauchy.norm());
    }
}

/// At the pacing peak the two formulations differ by discretisation error: u_y at the middle of
/// the free top side and σ₁₁ at the centre differ by < 1 % at h = 20 and the differences shrink
/// by more than 1.5× at h = 10 (measured: 0.127 → 0.050 for u_y, 0.119 → 0.024 for σ₁₁).
#[test]
fn formulations_agree_on_the_pacing_snapshot_and_converge_together() {
    let mut diffs = Vec::new();
    for h in [20.0, 10.0] {
        let mesh = unstructured_rectangle(250.0, 250.0, h).unwrap();
        let ta = vec![0.0; mesh.n_nodes()];
        let loc = PointLocator::new(&mesh);
        let top = loc.locate(&mesh, [125.0, 250.0]).unwrap();
        let centre = loc.locate(&mesh, [125.0, 125.0]).unwrap();
        let mut vals = Vec::new();
        for mixed in [false, true] {
            let mut m = build(&mesh, &pacing_peak(), mixed);
            let x = solve(&mut m, &ta, 2);
            let uy = m.displacement_at(&x, top.triangle, top.barycentric)[1];
            let s11 = m
                .point_stress(&x, &ta, centre.triangle, centre.barycentric)
                .unwrap()
                .cauchy[(0, 0)];
            vals.push((uy, s11));
        }
        let (th, mp) = (vals[0], vals[1]);
        println!(
            "h = {h}: Taylor–Hood u_y {:.5} σ11 {:.5}; mixed-primal u_y {:.5} σ11 {:.5}",
            th.0, th.1, mp.0, mp.1
        );
        assert!((th.0 - mp.0).abs() < 0.01 * th.0.abs());
        assert!((th.1 - mp.1).abs() < 0.01 * th.1.abs());
        diffs.push(((th.0 - mp.0).abs(), (th.1 - mp.1).abs()));
    }
    assert!(diffs[1].0 < diffs[0].0 / 1.5, "{diffs:?}");
    assert!(diffs[1].1 < diffs[0].1 / 1.5, "{diffs:?}");
}

#[test]
fn undetermined_pressure_is_refused() {
    let mesh = unstructured_rectangle(10.0, 10.0, 2.0).unwrap();
    let all_rollers = MechanicsBcs {
        edges: [side::LEFT, side::RIGHT, side::TOP, side::BOTTOM]
            .map(|s| (s, EdgeCondition::Roller))
            .to_vec(),
        pinned: vec![],
    };
    let e = MixedPrimal::new(&mesh, &all_rollers, MixedPrimalParams::default()).unwrap_err();
    assert_eq!(e, BcError::PressureUndetermined { piece: None });
    // The penalty variant determines the pressure: accepted.
    let penalty = MixedPrimalParams {
        exact_incompressibility: false,
        ..MixedPrimalParams::default()
    };
    assert!(MixedPrimal::new(&mesh, &all_rollers, penalty).is_ok());
    // Uniaxial stretch without the pin: the translation in y is free.
    let no_pin = MechanicsBcs {
        pinned: vec![],
        ..MechanicsBcs::uniaxial_stretch(1.0, [0.0, 0.0])
    };
    match MixedPrimal::new(&mesh, &no_pin, MixedPrimalParams::default()) {
        Err(BcError::RigidMotion { mode, .. }) => assert_eq!(mode, "translation in y"),
        other => panic!("{other:?}"),
    }
    // Nothing prescribed: all three rigid motions are free.
    match MixedPrimal::new(
        &mesh,
        &MechanicsBcs::default(),
        MixedPrimalParams::default(),
    ) {
        Err(BcError::RigidMotion { mode, .. }) => {
            assert_eq!(mode, "rotation and translation in x and translation in y")
        }
        other => panic!("{other:?}"),
    }
    let bad_tag = MechanicsBcs {
        edges: vec![(99, EdgeCondition::Clamped)],
        pinned: vec![],
    };
    assert_eq!(
        MixedPrimal::new(&mesh, &bad_tag, MixedPrimalParams::default()).unwrap_err(),
        BcError::UnknownTag { tag: 99 }
    );
}
