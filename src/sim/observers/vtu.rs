//! The ParaView time series of a run: `state.pvd` and `vtu/state_NNNNNNNN.vtu` at the start,
//! every `output.vtu_every` and at the last step. Point data V, r, Tₐ, activation_time (−1 =
//! not activated, when an activation map is given) and, coupled, the displacement (ParaView's
//! Warp By Vector shows the deformed body); cell data of a coupled run: the reference
//! diffusion tensor D, the Piola pull-back of the unstressed diffusion, the second
//! Piola–Kirchhoff and Cauchy stresses and the pressure (element means); on fibred tissue the
//! reference fibre f₀ of every element (`fibre`, z = 0); with regions the label of every
//! element (`region`: 0 the background, k the k-th `[[region]]`). The PVD is rewritten
//! atomically after every snapshot, so a killed run leaves a readable series.

use super::activation::{lock, SharedActivation};
use crate::coupling::ElementTensors;
use crate::io::checkpoint::{Decoder, Encoder};
use crate::io::vtu::{write_vtu, Field, PvdWriter, VtuCompression};
use crate::sim::error::{ResumeError, SimError};
use crate::sim::observer::{Cadence, Observer};
use crate::sim::Simulation;
use nalgebra::Matrix2;
use std::path::PathBuf;

/// Writes the VTU/PVD series.
pub struct VtuObserver {
    dir: PathBuf,
    cadence: Cadence,
    pvd: PvdWriter,
    activation: Option<SharedActivation>,
    compression: VtuCompression,
}

fn flat(m: &Matrix2<f64>) -> [f64; 4] {
    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]]
}

impl VtuObserver {
    /// A series in `dir` every `cadence`, with the activation times of `activation`.
    pub fn new(dir: PathBuf, cadence: Cadence, activation: Option<SharedActivation>) -> Self {
        Self {
            pvd: PvdWriter::new(&dir.join("state.pvd")),
            dir,
            cadence,
            activation,
            compression: VtuCompression::None,
        }
    }

    /// The same series with its arrays stored as `compression` says.
    pub fn compressed(self, compression: VtuCompression) -> Self {
        Self {
            compression,
            ..self
        }
    }

    fn write(&mut self, sim: &Simulation) -> Result<(), SimError> {
        let name = format!("vtu/state_{:08}.vtu", sim.step_count());
        let path = self.dir.join(&name);
        let state = sim.state();
        let at: Vec<f64> = self
            .activation
            .as_ref()
            .map(|a| {
                lock(a)
                    .times
                    .iter()
                    .map(|&x| if x.is_nan() { -1.0 } else { x })
                    .collect()
            })
            .unwrap_or_default();
        let mut point_fields = vec![Field::scalar("V", &state.v)];
        let names = sim.stepper().params().kinetics.variables();
        for (name, y) in names.iter().zip(&state.ionic) {
            point_fields.push(Field::scalar(name.name, y));
        }
        point_fields.push(Field::scalar("Ta", &state.ta));
        if self.activation.is_some() {
            point_fields.push(Field::scalar("activation_time", &at));
        }
        // The fibre stretch λ that the stretch-activated current reads (runs with one).
        if let Some(sc) = sim.stepper().stretch_coupling() {
            point_fields.push(Field::scalar("fibre_stretch", &sc.stretch));
        }
        let deformation = sim.output_deformation();
        let tensors: Option<Vec<ElementTensors>> = sim
            .coupling()
            .map(|c| c.mechanics.element_tensors(sim.mesh()));
        let full = |f: fn(&ElementTensors) -> &Matrix2<f64>| -> Vec<[f64; 4]> {
            tensors.iter().flatten().map(|e| flat(f(e))).collect()
        };
        let (pullback, pk2, cauchy) =
            (full(|e| &e.pullback), full(|e| &e.pk2), full(|e| &e.cauchy));
        let pressure: Vec<f64> = tensors.iter().flatten().map(|e| e.pressure).collect();
        // The 2D diffusion and stress tensors have no out-of-plane part: zz = 0.
        let mut cell_fields = Vec::new();
        let fibres: Vec<[f64; 2]> = sim
            .fibres()
            .map(|f| f.directions().iter().map(|d| [d.x, d.y]).collect())
            .unwrap_or_default();
        if sim.fibres().is_some() {
            cell_fields.push(Field::vector2("fibre", &fibres));
        }
        let region: Vec<f64> = sim
            .regions()
            .map(|r| r.of_element.iter().map(|&l| f64::from(l)).collect())
            .unwrap_or_default();
        if sim.regions().is_some() {
            cell_fields.push(Field::scalar("region", &region));
        }
        if let Some(d) = &deformation {
            point_fields.push(Field::vector2("displacement", &d.displacement));
            cell_fields.push(Field::tensor2("diffusion_tensor_reference", &d.diffusion));
        }
        if tensors.is_some() {
            cell_fields.push(Field::tensor2("diffusion_pullback_D0_Cinv", &pullback));
            cell_fields.push(Field::tensor2("second_piola_kirchhoff", &pk2));
            cell_fields.push(Field::tensor2("cauchy_stress", &cauchy));
            cell_fields.push(Field::scalar("pressure", &pressure));
        }
        let mesh = sim.mesh();
        write_vtu(
            &path,
            &mesh.points,
            &mesh.triangles,
            &point_fields,
            &cell_fields,
            self.compression,
        )
        .map_err(|e| SimError::output(&path, e))?;
        self.pvd
            .push(sim.time(), &name)
            .map_err(|e| SimError::output(self.dir.join("state.pvd"), e))
    }
}

impl Observer for VtuObserver {
    fn name(&self) -> &str {
        "vtu"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.write(sim)
    }

    fn resume(&mut self, _sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        let bad = |source| ResumeError::Section {
            section: "vtu".into(),
            source,
        };
        let k = d.u64().map_err(bad)?;
        let mut entries = Vec::new();
        for _ in 0..k {
            let t = d.f64().map_err(bad)?;
            entries.push((t, d.str().map_err(bad)?));
        }
        self.pvd = PvdWriter::with_entries(&self.dir.join("state.pvd"), entries);
        self.pvd
            .rewrite()
            .map_err(|e| SimError::output(self.dir.join("state.pvd"), e))
    }

    fn next_event_after(&self, step: u64) -> Option<u64> {
        self.cadence.next_after(step)
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        if self.cadence.is_due(sim.step_count()) || last {
            self.write(sim)?;
        }
        Ok(())
    }

    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        let entries = self.pvd.entries();
        e.u64(entries.len() as u64);
        for (t, name) in entries {
            e.f64(*t);
            e.str(name);
        }
        Ok(())
    }
}
