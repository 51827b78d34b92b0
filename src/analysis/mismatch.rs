//! The uncertainty model of the robustness analysis (docs/method.md#robustness): a plant
//! that differs from the design's, closed with the design's nominal controller.
//!
//! A [`Mismatch`] multiplies
//! - each stage parameter of each stage (`plant.pendulum.stages[s]`, [`Parameter::STAGE`])
//!   by a factor; the perturbed pendulum is rebuilt from its parameters
//!   (`plant::pendulum_matrices`, modes, modal model, ZOH);
//! - each sensor's reading by a calibration factor (the controller reads `g_j y_j`: the rows
//!   of the perturbed plant's `C_y` scaled);
//! - each actuator's drive by a calibration factor (the plant receives `g_a u_a`: the columns
//!   of `B_u` scaled);
//!
//! and delays the applied drive by `extra_delay` whole samples
//! (`closed_loop::modal_loop_delayed`). The estimator and the controllers stay nominal: the
//! estimator reads the perturbed sensors and integrates the drive it computed.
//!
//! Draws ([`Mismatch::draw`]): trial t uses `ChaCha8Rng::seed_from_u64(seed)` with
//! `set_stream(t)` and draws, always all of them and in this order, 8 uniforms per stage
//! (factor `1 + p(2u − 1)`), one per sensor, one per actuator, then one for the delay
//! (`⌊u (N + 1)⌋`, capped at N). Parameters not selected are then reset to nominal, so a
//! subset of parameters sees the same draws as the full set (paired), and the stage factors
//! are those of the paper's model alone (the calibration and delay draws come after them).

use nalgebra::DMatrix;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

use super::closed_loop::{self, LoopSystem};
use crate::design::{Parameter, PendulumSpec, PlantSpec};
use crate::estimator::{DiscreteModel, ModalModel};
use crate::pipeline::Generated;
use crate::sos::Cascade;

/// A plant that differs from the design's: factors of 1 and a delay of 0 are the nominal
/// plant.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// 8 factors per stage, in [`Parameter::STAGE`] order; empty for `plant.matrices`.
    pub stage: Vec<f64>,
    /// One factor per sensor.
    pub sensor_gain: Vec<f64>,
    /// One factor per actuator.
    pub actuator_gain: Vec<f64>,
    /// Whole samples of extra delay on the applied drive.
    pub extra_delay: usize,
}

/// One scalar of a [`Mismatch`], named by where it lives in the design file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coordinate {
    /// `(stage index, parameter)`.
    Stage(usize, Parameter),
    Sensor(usize),
    Actuator(usize),
}

impl Mismatch {
    /// The nominal plant of `g`.
    pub fn nominal(g: &Generated) -> Mismatch {
        Mismatch {
            stage: vec![1.0; 8 * stage_count(g)],
            sensor_gain: vec![1.0; g.design.sensors.len()],
            actuator_gain: vec![1.0; g.design.actuators.len()],
            extra_delay: 0,
        }
    }

    /// Trial `index` of the seeded draws (module docs), with the parameters outside
    /// `selected` at nominal.
    pub fn draw(
        g: &Generated,
        seed: u64,
        index: u64,
        spread: f64,
        selected: &[Parameter],
        max_extra_delay: usize,
    ) -> Mismatch {
        let mut rng = trial_rng(seed, index);
        let mut next = || factor(&mut rng, spread);
        let mut m = Mismatch::nominal(g);
        for (k, f) in m.stage.iter_mut().enumerate() {
            let x = next();
            if selected.contains(&Parameter::STAGE[k % 8]) {
                *f = x;
            }
        }
        for (list, p) in [
            (&mut m.sensor_gain, Parameter::SensorGain),
            (&mut m.actuator_gain, Parameter::ActuatorGain),
        ] {
            for f in list.iter_mut() {
                let x = next();
                if selected.contains(&p) {
                    *f = x;
                }
            }
        }
        let u: f64 = rng.random();
        if selected.contains(&Parameter::ExtraDelaySamples) {
            m.extra_delay = ((u * (max_extra_delay + 1) as f64) as usize).min(max_extra_delay);
        }
        m
    }

    /// Every continuous scalar of the model that `selected` covers and that enters the
    /// plant, in a stable order: stages top to bottom, parameters in [`Parameter::STAGE`]
    /// order, then sensors, then actuators. A stage parameter enters when changing it by
    /// 10 % changes the pendulum's mass or stiffness matrices at all (the pitch fields of an
    /// `x` pendulum do not; nor do a stage's wire radius and modulus when its wires meet at
    /// one point, half-separation 0, because the axial stiffness then carries no pitch
    /// stiffness, docs/pendulum-model.md).
    pub fn coordinates(g: &Generated, selected: &[Parameter]) -> Vec<Coordinate> {
        let mut out = Vec::new();
        if let PlantSpec::Pendulum(p) = &g.design.plant {
            let nominal = crate::plant::pendulum_matrices(p);
            for s in 0..p.stages.len() {
                for param in Parameter::STAGE {
                    if !selected.contains(&param) {
                        continue;
                    }
                    let mut probe = p.clone();
                    param.apply(&mut probe.stages[s], 1.1);
                    let changed = crate::plant::pendulum_matrices(&probe);
                    if changed.0 != nominal.0 || changed.1 != nominal.1 || changed.2 != nominal.2 {
                        out.push(Coordinate::Stage(s, param));
                    }
                }
            }
        }
        if selected.contains(&Parameter::SensorGain) {
            out.extend((0..g.design.sensors.len()).map(Coordinate::Sensor));
        }
        if selected.contains(&Parameter::ActuatorGain) {
            out.extend((0..g.design.actuators.len()).map(Coordinate::Actuator));
        }
        out
    }

    pub fn get(&self, c: Coordinate) -> f64 {
        match c {
            Coordinate::Stage(s, p) => self.stage[8 * s + stage_index(p)],
            Coordinate::Sensor(j) => self.sensor_gain[j],
            Coordinate::Actuator(a) => self.actuator_gain[a],
        }
    }

    pub fn set(&mut self, c: Coordinate, factor: f64) {
        match c {
            Coordinate::Stage(s, p) => self.stage[8 * s + stage_index(p)] = factor,
            Coordinate::Sensor(j) => self.sensor_gain[j] = factor,
            Coordinate::Actuator(a) => self.actuator_gain[a] = factor,
        }
    }
}

/// The generator of trial `index`: ChaCha8 seeded with `seed`, stream `index`.
pub fn trial_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// The next factor `1 + p(2u − 1)`, u uniform on [0, 1).
pub fn factor(rng: &mut ChaCha8Rng, spread: f64) -> f64 {
    let u: f64 = rng.random();
    1.0 + spread * (2.0 * u - 1.0)
}

impl Coordinate {
    /// The design-file path of the scalar (`plant.pendulum.stages[1].mass_kg`); a
    /// calibration is not a design field: `sensors[0].gain` names the factor on sensor 0.
    pub fn json_path(self) -> String {
        match self {
            Coordinate::Stage(s, p) => format!(
                "plant.pendulum.stages[{s}].{}",
                p.stage_field().unwrap_or("?")
            ),
            Coordinate::Sensor(j) => format!("sensors[{j}].gain"),
            Coordinate::Actuator(a) => format!("actuators[{a}].gain"),
        }
    }

    /// A short human name (`M2 mass`, `sensor M1_X gain`).
    pub fn label(self, g: &Generated) -> String {
        match self {
            Coordinate::Stage(s, p) => {
                let name = match &g.design.plant {
                    PlantSpec::Pendulum(pend) => pend.stages[s].name.as_str(),
                    PlantSpec::Matrices(_) => "?",
                };
                format!("{name} {}", p.label())
            }
            Coordinate::Sensor(j) => format!("sensor {} gain", g.design.sensors[j].name),
            Coordinate::Actuator(a) => format!("actuator {} gain", g.design.actuators[a].name),
        }
    }

    pub fn parameter(self) -> Parameter {
        match self {
            Coordinate::Stage(_, p) => p,
            Coordinate::Sensor(_) => Parameter::SensorGain,
            Coordinate::Actuator(_) => Parameter::ActuatorGain,
        }
    }
}

fn stage_index(p: Parameter) -> usize {
    Parameter::STAGE.iter().position(|q| *q == p).unwrap_or(0)
}

fn stage_count(g: &Generated) -> usize {
    match &g.design.plant {
        PlantSpec::Pendulum(p) => p.stages.len(),
        PlantSpec::Matrices(_) => 0,
    }
}

/// The perturbed pendulum's modal and ZOH models for stage factors `factors` (8 per stage,
/// [`Parameter::STAGE`] order; only the `selected` ones applied), or `None` if its stiffness
/// is not positive definite.
pub fn perturbed_models(
    g: &Generated,
    nominal: &PendulumSpec,
    factors: &[f64],
    selected: &[Parameter],
) -> Option<(ModalModel, DiscreteModel)> {
    let mut p = nominal.clone();
    for (s, stage) in p.stages.iter_mut().enumerate() {
        for (k, param) in Parameter::STAGE.iter().enumerate() {
            if selected.contains(param) {
                param.apply(stage, factors[8 * s + k]);
            }
        }
    }
    let (mass, stiffness, ground) = crate::plant::pendulum_matrices(&p);
    let mut plant = g.plant.clone();
    plant.mass = mass;
    plant.stiffness = stiffness;
    plant.ground_input = ground;
    let (_, modal, dm) = crate::pipeline::plant_models(
        &plant,
        g.design.modal_damping_ratio,
        g.design.sample_rate_hz,
    )
    .ok()?;
    Some((modal, dm))
}

/// The closed loop of `g`'s nominal controller around the plant `m` describes, with the
/// perturbed plant's modal model (for settling), or `None` if that plant's stiffness is not
/// positive definite.
pub fn perturbed_loop(
    g: &Generated,
    m: &Mismatch,
    cascades: &[Cascade],
) -> Option<(ModalModel, LoopSystem)> {
    let (modal, mut dm) = match &g.design.plant {
        PlantSpec::Pendulum(p) => perturbed_models(g, p, &m.stage, &Parameter::STAGE)?,
        PlantSpec::Matrices(_) => (g.modal.clone(), g.estimator.model.clone()),
    };
    scale_rows(&mut dm.c, &m.sensor_gain);
    let mut bt = dm.b.transpose();
    scale_rows(&mut bt, &m.actuator_gain);
    dm.b = bt.transpose();
    let sys = closed_loop::modal_loop_delayed(
        &dm,
        &g.estimator,
        cascades,
        &g.controller.drive,
        m.extra_delay,
    );
    Some((modal, sys))
}

fn scale_rows(x: &mut DMatrix<f64>, factors: &[f64]) {
    for (i, f) in factors.iter().enumerate() {
        if *f != 1.0 {
            x.row_mut(i).scale_mut(*f);
        }
    }
}

/// max |λ| of the closed loop around the plant `m` describes: +∞ when that plant's
/// stiffness is not positive definite or its eigenvalues cannot be computed (both count as
/// unstable).
pub fn spectral_radius(g: &Generated, m: &Mismatch, cascades: &[Cascade]) -> f64 {
    let Some((_, sys)) = perturbed_loop(g, m, cascades) else {
        return f64::INFINITY;
    };
    match sys.poles() {
        Ok(p) => {
            let r = closed_loop::spectral_radius(&p);
            if r.is_nan() { f64::INFINITY } else { r }
        }
        Err(_) => f64::INFINITY,
    }
}
