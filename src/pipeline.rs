//! The whole generation, design → checked controller
//! (docs/method.md#how-modalgen-realises-it). Pure: no I/O.

use num_complex::Complex64;

use crate::Error;
use crate::banks::{self, Bank, Channel, Role};
use crate::control;
use crate::design::{Design, bank_names};
use crate::discrete::{self, ZZpk};
use crate::estimator::{self, DiscreteModel, Estimator, ModalModel};
use crate::modes::{self, Modes};
use crate::plant::{self, Plant};
use crate::realise::{self, Controller};
use crate::sos::Cascade;

mod redesign;
pub use redesign::{RedesignError, redesign};

/// Options that are not part of the design.
#[derive(Clone, Copy, Debug, Default)]
pub struct Options {
    /// Emit even when the closed loop is unstable (the report says so).
    pub allow_unstable: bool,
}

/// Everything generation computed, for emitters, reports and tests.
#[derive(Clone, Debug)]
pub struct Generated {
    pub design: Design,
    pub plant: Plant,
    pub modes: Modes,
    pub modal: ModalModel,
    pub estimator: Estimator,
    /// Discretised per-mode controllers (z-plane), in mode order.
    pub controllers: Vec<ZZpk>,
    pub controller: Controller,
    /// Closed-loop poles of the assembled banks with the ZOH plant.
    pub closed_loop_poles: Vec<Complex64>,
    /// A light re-synthesis ([`redesign()`]): the estimator and the modal controllers are
    /// `design`'s, but the estimator banks and `closed_loop_poles` are not re-derived, so it
    /// is only for analysis; emitters and the fixed-point check refuse it.
    pub light: bool,
}

impl Generated {
    /// An error unless this is a complete generation (not [`redesign()`]'s light variant):
    /// `what` is the stage that needs the banks.
    pub fn require_complete(&self, what: &'static str) -> Result<(), Error> {
        if self.light {
            return Err(Error::Stage {
                stage: what,
                message: "a light re-synthesis (estimator banks not re-derived) cannot be \
                          emitted or checked in fixed point; generate the design in full"
                    .to_string(),
            });
        }
        Ok(())
    }

    pub fn closed_loop_spectral_radius(&self) -> f64 {
        crate::numerics::spectral_radius(&self.closed_loop_poles)
    }

    /// Modal controller cascades in mode order.
    pub fn controller_cascades(&self) -> Vec<Cascade> {
        let mut v: Vec<(usize, Cascade)> = self
            .controller
            .banks
            .iter()
            .filter(|b| b.role == Role::ModalController)
            .map(|b| (b.output_index, b.cascade.clone()))
            .collect();
        v.sort_by_key(|(i, _)| *i);
        v.into_iter().map(|(_, c)| c).collect()
    }
}

fn stage(stage: &'static str) -> impl Fn(String) -> Error {
    move |message| Error::Stage { stage, message }
}

/// The models of a plant every later stage works on: its modes, the modal model with
/// damping ratio `modal_damping_ratio`, and its ZOH discretisation at `sample_rate_hz`.
/// Generation runs this once; the Monte-Carlo once per perturbed plant.
pub fn plant_models(
    plant: &Plant,
    modal_damping_ratio: f64,
    sample_rate_hz: f64,
) -> Result<(Modes, ModalModel, DiscreteModel), crate::numerics::NumericsError> {
    let modes = modes::decompose(plant)?;
    let modal = ModalModel::new(plant, &modes, modal_damping_ratio);
    let discrete_model = DiscreteModel::new(&modal, sample_rate_hz);
    Ok((modes, modal, discrete_model))
}

/// Run the pipeline on a validated design.
pub fn generate(design: &Design, options: Options) -> Result<Generated, Error> {
    let plant = plant::build(design);
    let (modes, modal, discrete_model) =
        plant_models(&plant, design.modal_damping_ratio, design.sample_rate_hz)
            .map_err(|e| stage("modes")(e.0))?;
    check_sample_rate(design, &modes)?;
    check_detectable(design, &modes, &modal)?;
    let (q1, q2) =
        estimator::sampled_weights(&design.estimator, design.sample_rate_hz, modes.len());
    let estimator =
        estimator::design(discrete_model, q1, q2).map_err(|e| stage("estimator")(e.0))?;
    let radius = estimator.spectral_radius();
    if radius >= 1.0 {
        return Err(stage("estimator")(format!(
            "the estimator is not stable: max |eig(A − L C)| = {radius}"
        )));
    }
    let drive = control::drive_matrix(&modal.input, design.control.force_map)
        .map_err(|e| stage("control")(e.0))?;

    let mut bank_list = estimator_banks(design, &estimator, modes.len())?;
    let (controller_banks, controllers) = controller_banks(design, &modes)?;
    bank_list.extend(controller_banks);
    bank_list.extend(classic_banks(design)?);
    check_banks(design, &bank_list)?;
    let controller = Controller {
        sample_rate_hz: design.sample_rate_hz,
        sensor_count: design.sensors.len(),
        actuator_count: design.actuators.len(),
        mode_count: modes.len(),
        drive,
        banks: bank_list,
        actuator_limits: design.output.actuator_limits.clone(),
        engage_ramp_samples: design.output.engage_ramp_samples(design.sample_rate_hz),
    };
    let acl = realise::closed_loop(&estimator.model, &controller);
    let closed_loop_poles =
        realise::closed_loop_poles(&acl).map_err(|e| stage("closed loop")(e.0))?;
    let outside: Vec<Complex64> = closed_loop_poles
        .iter()
        .copied()
        .filter(|p| p.norm() >= 1.0)
        .collect();
    if !outside.is_empty() && !options.allow_unstable {
        return Err(Error::Unstable {
            poles: outside,
            sample_rate_hz: design.sample_rate_hz,
        });
    }
    Ok(Generated {
        design: design.clone(),
        plant,
        modes,
        modal,
        estimator,
        controllers,
        controller,
        closed_loop_poles,
        light: false,
    })
}

/// Name of mode `i` (0-based) as the banks' inputs and outputs give it.
fn mode_name(i: usize) -> String {
    format!("mode{}", i + 1)
}

/// The estimator banks: for each mode, one bank per sensor, then one per actuator (the drive
/// banks), each realising that channel of the estimator.
fn estimator_banks(
    design: &Design,
    estimator: &Estimator,
    mode_count: usize,
) -> Result<Vec<Bank>, Error> {
    let prefix = &design.output.module_prefix;
    let capacity = design.output.sections_per_bank;
    let mut bank_list: Vec<Bank> = Vec::new();
    let sensor_names: Vec<&str> = design.sensors.iter().map(|s| s.name.as_str()).collect();
    let actuator_names: Vec<&str> = design.actuators.iter().map(|a| a.name.as_str()).collect();
    for i in 0..mode_count {
        for (role, inputs) in [
            (Role::EstimatorSensor, &sensor_names),
            (Role::EstimatorDrive, &actuator_names),
        ] {
            for (j, input) in inputs.iter().enumerate() {
                let name = bank_names::estimator(prefix, i, input, role == Role::EstimatorDrive);
                let ch = Channel::of_estimator(estimator, role, i, j);
                let cascade = banks::channel_cascade(&ch, capacity, &name)
                    .map_err(|e| stage("banks")(e.to_string()))?;
                bank_list.push(Bank {
                    name,
                    role,
                    input: input.to_string(),
                    output: mode_name(i),
                    input_index: j,
                    output_index: i,
                    capacity,
                    cascade,
                    design: None,
                });
            }
        }
    }
    Ok(bank_list)
}

/// The modal controller banks, one per mode (C_i(s) discretised by foton's method), and the
/// discretised controllers themselves, in mode order.
fn controller_banks(design: &Design, modes: &Modes) -> Result<(Vec<Bank>, Vec<ZZpk>), Error> {
    let prefix = &design.output.module_prefix;
    let capacity = design.output.sections_per_bank;
    let mut bank_list = Vec::with_capacity(modes.len());
    let mut controllers = Vec::with_capacity(modes.len());
    for (i, mc) in design.control.modes.iter().enumerate() {
        let name = bank_names::controller(prefix, i);
        let (z, cascade, text) =
            mode_controller(modes.frequencies_rad_s[i], mc, design.sample_rate_hz)
                .map_err(|e| stage("control")(format!("{name}: {e}")))?;
        check_capacity(&name, &cascade, capacity)?;
        bank_list.push(Bank {
            name,
            role: Role::ModalController,
            input: mode_name(i),
            output: format!("{}_force", mode_name(i)),
            input_index: i,
            output_index: i,
            capacity,
            cascade,
            design: Some(text),
        });
        controllers.push(z);
    }
    Ok((bank_list, controllers))
}

/// Mode controller `mc` of a mode at `mode_frequency_rad_s`, as foton discretises the product
/// C_i(s)·extra ([`control::controller_factors`]: each factor on its own, sections in
/// factor order): the z-plane product, its sections, and the DESIGN string
/// (`zpk(...)` of C_i in rad/s, then `*` and the shaping as written).
fn mode_controller(
    mode_frequency_rad_s: f64,
    mc: &crate::design::ModeControl,
    sample_rate_hz: f64,
) -> Result<(ZZpk, crate::sos::Cascade, String), discrete::DiscretiseError> {
    let factors = control::controller_factors(mode_frequency_rad_s, mc);
    let z = discrete::foton_bilinear_factors(&factors, sample_rate_hz)?;
    let cascade = discrete::foton_cascade_factors(&factors, sample_rate_hz)?;
    let mut text = crate::foton::zpk_design_string(&factors[0]);
    if let Some(extra) = &mc.extra {
        text.push('*');
        text.push_str(&extra.design);
    }
    Ok((z, cascade, text))
}

/// The classic banks (`classic[i]`): the baseline filter from its foton design string.
fn classic_banks(design: &Design) -> Result<Vec<Bank>, Error> {
    let prefix = &design.output.module_prefix;
    let capacity = design.output.sections_per_bank;
    let mut bank_list = Vec::with_capacity(design.classic.len());
    for cl in &design.classic {
        let s_name = &design.sensors[cl.sensor].name;
        let a_name = &design.actuators[cl.actuator].name;
        let name = bank_names::classic(prefix, s_name, a_name);
        // foton sections each factor of a product on its own and concatenates the rows
        // (observed in L1ISIHAM4.txt); the transfer function is the merged filter's.
        let factors = crate::foton::parse_design_factors_at(&cl.design, design.sample_rate_hz)
            .map_err(|e| stage("classic")(format!("{name}: {e}")))?;
        let cascade = discrete::foton_cascade_factors(&factors, design.sample_rate_hz)
            .map_err(|e| stage("classic")(format!("{name}: {e}")))?;
        check_capacity(&name, &cascade, capacity)?;
        bank_list.push(Bank {
            name,
            role: Role::Classic,
            input: s_name.clone(),
            output: a_name.clone(),
            input_index: cl.sensor,
            output_index: cl.actuator,
            capacity,
            cascade,
            design: Some(cl.design.clone()),
        });
    }
    Ok(bank_list)
}

/// Every bank stable on its stored coefficients (the names were checked at the door:
/// `design::bank_names`).
fn check_banks(design: &Design, bank_list: &[Bank]) -> Result<(), Error> {
    for b in bank_list {
        let integrator = b.role == Role::Classic
            && design
                .classic
                .iter()
                .any(|c| c.sensor == b.input_index && c.actuator == b.output_index && c.integrator);
        check_bank_stable(b, integrator)?;
    }
    Ok(())
}

/// Every emitted bank must be stable on its stored coefficients
/// ([`crate::sos::Sos::poles_inside_unit_circle`]):
/// a bank with a pole on or outside the unit circle grows without bound in the front end.
/// The one exception is a classic filter that declares an integrator
/// (`classic[i].integrator`): poles at z = 1 (within 1e-9) are then allowed.
fn check_bank_stable(bank: &Bank, integrator: bool) -> Result<(), Error> {
    for (k, sos) in bank.cascade.sections.iter().enumerate() {
        if sos.poles_inside_unit_circle() {
            continue;
        }
        let outside: Vec<Complex64> = sos
            .poles()
            .into_iter()
            .filter(|p| p.norm() >= 1.0 && !(integrator && (p - 1.0).norm() <= 1e-9))
            .collect();
        if let Some(p) = outside.first() {
            return Err(stage("banks")(format!(
                "bank {} would be unstable: second-order section {} has a pole at z = \
                 {:.9}{:+.9}i (|z| = {:.9}); nothing was written. A classic filter with a pole \
                 at s = 0 must declare \"integrator\": true; any other pole must be stable",
                bank.name,
                k + 1,
                p.re,
                p.im,
                p.norm()
            )));
        }
    }
    Ok(())
}

fn check_capacity(name: &str, cascade: &Cascade, capacity: usize) -> Result<(), Error> {
    if cascade.sections.len() > capacity {
        return Err(stage("banks")(format!(
            "bank {name} needs {} second-order sections, more than the bank capacity {capacity} \
             (output.sections_per_bank)",
            cascade.sections.len()
        )));
    }
    Ok(())
}

/// A mode that no sensor sees (|C_m| column ≤ 1e-12 of the largest entry) cannot be
/// estimated: undamped, the DARE has no stabilising solution (A − L C keeps a pole on the
/// unit circle); damped, its estimator rows are zero and so are its estimator banks.
fn check_detectable(design: &Design, modes: &Modes, modal: &ModalModel) -> Result<(), Error> {
    let scale = modal.output.amax();
    for i in 0..modes.len() {
        if modal.output.column(i).amax() <= 1e-12 * scale {
            let consequence = if design.modal_damping_ratio > 0.0 {
                ", so its estimate would stay zero and its estimator banks would be identically zero"
            } else {
                " and is undamped (plant.modal_damping_ratio = 0), so no estimator can track it"
            };
            return Err(Error::Invalid {
                path: "sensors",
                message: format!(
                    "mode {} ({:.6} Hz, {}) is seen by no sensor{consequence}; add a sensor \
                     that sees it",
                    i + 1,
                    modes.frequency_hz(i),
                    modes.characters[i]
                ),
            });
        }
    }
    Ok(())
}

/// The controller pole frequency must stay well below Nyquist: foton's prewarp
/// `tan(|r|/2fs)` diverges at fs/2, and above fs/4 the warp exceeds 27 %.
fn check_sample_rate(design: &Design, modes: &Modes) -> Result<(), Error> {
    let fs = design.sample_rate_hz;
    for (i, mc) in design.control.modes.iter().enumerate() {
        let f_mode = modes.frequency_hz(i);
        let f_pole = mc.pole_ratio * f_mode;
        if f_pole >= 0.25 * fs {
            return Err(Error::Invalid {
                path: "sample_rate_hz",
                message: format!(
                    "{fs} Hz is too low for mode {} ({f_mode:.6} Hz, controller \
                     pole at {f_pole:.6} Hz): every controller pole (pole_ratio × mode \
                     frequency) must be below sample_rate_hz/4 = {} Hz",
                    i + 1,
                    0.25 * fs
                ),
            });
        }
    }
    Ok(())
}
