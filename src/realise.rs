//! The assembled real-time controller (docs/wiring.md#per-sample) and its checks.
//!
//! Per sample k: read y[k]; `f_i = C_i(η̂_i[k])`; `u[k] = D f` (D = −T, the drive matrix);
//! `η̂[k+1] = Σ Ey(y[k]) + Σ Eu(u[k])` from the estimator banks; output u[k]. For analysis
//! u[k] is applied by zero-order hold at kT (no extra latency).

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::banks::{Bank, Role};
use crate::estimator::{DiscreteModel, Estimator};
use crate::numerics::{self, NumericsError};
use crate::sos::{self, Biquad, Cascade};

/// Banks, drive matrix and signal counts: everything the front end runs.
#[derive(Clone, Debug)]
pub struct Controller {
    pub sample_rate_hz: f64,
    pub sensor_count: usize,
    pub actuator_count: usize,
    pub mode_count: usize,
    /// `u = drive · f` (actuators × modes); includes the minus sign.
    pub drive: DMatrix<f64>,
    pub banks: Vec<Bank>,
    /// Per actuator, the clamp |u_l| ≤ limit applied after the drive matrix
    /// (`output.actuator_limits`); `None`: no clamp.
    pub actuator_limits: Option<Vec<f64>>,
    /// Length of the engage ramp in samples (`output.engage_ramp_s` · fs); 0: at once.
    pub engage_ramp_samples: u32,
}

type CMatrix = DMatrix<Complex64>;

fn c(v: f64) -> Complex64 {
    Complex64::new(v, 0.0)
}

impl Controller {
    /// Where actuator `l`'s drive stops, given its fixed-point full scale: its
    /// `actuator_limits` entry where the design has one (at most the full scale by
    /// validation; the smaller of the two in any case), else the full scale.
    pub fn drive_limit(&self, l: usize, full_scale: f64) -> f64 {
        self.actuator_limits
            .as_ref()
            .map_or(full_scale, |lims| lims[l].min(full_scale))
    }

    fn banks_of(&self, role: Role) -> impl Iterator<Item = &Bank> {
        self.banks.iter().filter(move |b| b.role == role)
    }

    /// MIMO response y → u at `frequency_hz` of the assembled banks:
    /// `u = D C(z) z⁻¹ (E_y y + E_u u)` ⇒ `K = (I − D C z⁻¹ E_u)⁻¹ D C z⁻¹ E_y`.
    pub fn response(&self, frequency_hz: f64) -> Option<CMatrix> {
        let fs = self.sample_rate_hz;
        let (nm, ny, nu) = (self.mode_count, self.sensor_count, self.actuator_count);
        let mut ey = CMatrix::zeros(nm, ny);
        let mut eu = CMatrix::zeros(nm, nu);
        let mut ctrl = CMatrix::zeros(nm, nm);
        for b in self.banks_of(Role::EstimatorSensor) {
            ey[(b.output_index, b.input_index)] += b.cascade.response(frequency_hz, fs);
        }
        for b in self.banks_of(Role::EstimatorDrive) {
            eu[(b.output_index, b.input_index)] += b.cascade.response(frequency_hz, fs);
        }
        for b in self.banks_of(Role::ModalController) {
            ctrl[(b.output_index, b.input_index)] += b.cascade.response(frequency_hz, fs);
        }
        let zinv = sos::w_at(frequency_hz, fs) + 1.0;
        let d = self.drive.map(c);
        let dc = &d * &ctrl * zinv;
        let lhs = CMatrix::identity(nu, nu) - &dc * eu;
        lhs.lu().solve(&(dc * ey))
    }
}

/// The same MIMO response computed directly from the discrete state-space estimator and the
/// controllers' transfer functions, not from the estimator banks:
/// `q̂ = (zI − F)⁻¹ (B u + L y)`, `u = D C(z) S q̂` (S selects the η entries) ⇒
/// `K = (I − D C S R B)⁻¹ D C S R L`, `R = (zI − F)⁻¹`.
pub fn direct_response(
    estimator: &Estimator,
    controllers: &[Cascade],
    drive: &DMatrix<f64>,
    frequency_hz: f64,
) -> Option<CMatrix> {
    let model = &estimator.model;
    let fs = model.sample_rate_hz;
    let n = model.state_count();
    let nm = n / 2;
    let nu = drive.nrows();
    let dz = sos::z_minus_one_at(frequency_hz, fs);
    let zi_minus_f = CMatrix::from_fn(n, n, |i, j| {
        (if i == j { dz } else { c(0.0) }) - c(estimator.f_minus_identity[(i, j)])
    });
    let lu = zi_minus_f.lu();
    let rb = lu.solve(&model.b.map(c))?;
    let rl = lu.solve(&estimator.l.map(c))?;
    let mut dcs = CMatrix::zeros(nu, n);
    for i in 0..nm {
        let ci = controllers[i].response(frequency_hz, fs);
        for a in 0..nu {
            dcs[(a, 2 * i)] = c(drive[(a, i)]) * ci;
        }
    }
    let lhs = CMatrix::identity(nu, nu) - &dcs * rb;
    lhs.lu().solve(&(dcs * rl))
}

/// A discrete state-space system stored as `(A − I, B, C, D)`.
#[derive(Clone, Debug)]
pub struct StateSpace {
    pub a_minus_identity: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

/// A cascade in the RCG biquad form
/// (docs/conventions.md#the-biquad-form-the-real-time-code-runs), state (w, u) per section,
/// with exactly the constants the emitted code runs (`sos::Biquad::from_sos`):
/// `w' = v + a11 w + a12 u`, `y = v + c1 w + c2 u`, `u' = w + u`.
/// Its `A − I = [[a11 − 1, a12], [1, 0]]`; `a11 − 1 = −(1 + a1) − 1` and
/// `a12 = −((1 + a1) + a2)` are exact for poles near z = 1 (Sterbenz).
/// Sections in series: `v₁ = g·x`, `v_{k+1} = y_k = v_k + C_k s_k`, so
/// `v_k = g x + Σ_{m<k} C_m s_m` and the output is `g x + Σ_m C_m s_m`.
pub fn cascade_state_space(cascade: &Cascade) -> StateSpace {
    let k = cascade.sections.len();
    let n = 2 * k;
    let mut am = DMatrix::zeros(n, n);
    let mut b = DMatrix::zeros(n, 1);
    let mut cc = DMatrix::zeros(1, n);
    let biquads: Vec<Biquad> = cascade.sections.iter().map(Biquad::from_sos).collect();
    for (i, q) in biquads.iter().enumerate() {
        let r = 2 * i;
        am[(r, r)] = q.a11 - 1.0;
        am[(r, r + 1)] = q.a12;
        am[(r + 1, r)] = 1.0;
        // w' gets v_i = g x + Σ_{m<i} C_m s_m.
        b[(r, 0)] = cascade.gain;
        for (m, prev) in biquads.iter().enumerate().take(i) {
            am[(r, 2 * m)] += prev.c1;
            am[(r, 2 * m + 1)] += prev.c2;
        }
        cc[(0, r)] = q.c1;
        cc[(0, r + 1)] = q.c2;
    }
    StateSpace {
        a_minus_identity: am,
        b,
        c: cc,
        d: DMatrix::from_element(1, 1, cascade.gain),
    }
}

/// The closed loop of the assembled controller (banks in biquad form, the one-sample delay,
/// the drive matrix) with the plant `plant` (the ZOH model), as `A_cl − I`.
/// State order: plant, then each estimator and modal-controller bank's states in bank order,
/// then the delay (η̂). Classic banks are a separate baseline loop, not part of it.
pub fn closed_loop(plant: &DiscreteModel, controller: &Controller) -> DMatrix<f64> {
    let np = plant.state_count();
    let nm = controller.mode_count;
    let loop_banks: Vec<&Bank> = controller
        .banks
        .iter()
        .filter(|b| b.role != Role::Classic)
        .collect();
    let realisations: Vec<StateSpace> = loop_banks
        .iter()
        .map(|b| cascade_state_space(&b.cascade))
        .collect();
    let mut offsets = Vec::with_capacity(controller.banks.len());
    let mut n = np;
    for r in &realisations {
        offsets.push(n);
        n += r.a_minus_identity.nrows();
    }
    let delay = n;
    n += nm;
    // Signals as rows over the closed-loop state: y = C_p x_p; f_i = C_ci s_ci + D_ci η̂_i;
    // u = D f.
    let mut y_rows = DMatrix::zeros(controller.sensor_count, n);
    y_rows
        .view_mut((0, 0), (controller.sensor_count, np))
        .copy_from(&plant.c);
    let mut f_rows = DMatrix::zeros(nm, n);
    for (bank, (r, &off)) in loop_banks.iter().zip(realisations.iter().zip(&offsets)) {
        if bank.role == Role::ModalController {
            let k = r.c.ncols();
            let mut row = f_rows.row_mut(bank.output_index);
            for j in 0..k {
                row[off + j] += r.c[(0, j)];
            }
            row[delay + bank.input_index] += r.d[(0, 0)];
        }
    }
    let u_rows = &controller.drive * &f_rows;
    let mut acl = DMatrix::zeros(n, n);
    acl.view_mut((0, 0), (np, np))
        .copy_from(&plant.a_minus_identity);
    let bu = &plant.b * &u_rows;
    acl.view_mut((0, 0), (np, n)).add_assign(&bu);
    for i in 0..nm {
        acl[(delay + i, delay + i)] = -1.0;
    }
    for (bank, (r, &off)) in loop_banks.iter().zip(realisations.iter().zip(&offsets)) {
        let k = r.a_minus_identity.nrows();
        acl.view_mut((off, off), (k, k))
            .add_assign(&r.a_minus_identity);
        let input_row = match bank.role {
            Role::EstimatorSensor => y_rows.row(bank.input_index).into_owned(),
            Role::EstimatorDrive => u_rows.row(bank.input_index).into_owned(),
            Role::ModalController => {
                let mut e = nalgebra::RowDVector::zeros(n);
                e[delay + bank.input_index] = 1.0;
                e
            }
            Role::Classic => continue,
        };
        // Bank states: s' = A s + B · input.
        for i in 0..k {
            for j in 0..n {
                acl[(off + i, j)] += r.b[(i, 0)] * input_row[j];
            }
        }
        // Estimator outputs sum into the delay: η̂' = Σ (C s + D · input).
        if matches!(bank.role, Role::EstimatorSensor | Role::EstimatorDrive) {
            let row = delay + bank.output_index;
            for j in 0..k {
                acl[(row, off + j)] += r.c[(0, j)];
            }
            for j in 0..n {
                acl[(row, j)] += r.d[(0, 0)] * input_row[j];
            }
        }
    }
    acl
}

trait AddAssignView {
    fn add_assign(&mut self, other: &DMatrix<f64>);
}

impl AddAssignView for nalgebra::DMatrixViewMut<'_, f64> {
    fn add_assign(&mut self, other: &DMatrix<f64>) {
        for j in 0..other.ncols() {
            for i in 0..other.nrows() {
                self[(i, j)] += other[(i, j)];
            }
        }
    }
}

/// Closed-loop poles `1 + eig(A_cl − I)`, sorted.
pub fn closed_loop_poles(a_minus_identity: &DMatrix<f64>) -> Result<Vec<Complex64>, NumericsError> {
    let mut poles: Vec<Complex64> = numerics::eigenvalues(a_minus_identity)?
        .into_iter()
        .map(|m| m + 1.0)
        .collect();
    numerics::sort_complex(&mut poles);
    Ok(poles)
}

/// Spectral radius of the controller with its outputs off and its estimator fed the drive
/// really applied (u_applied = 0, `simulate::RtController::update`): then nothing feeds
/// back inside the controller (η̂ is the delayed sum of estimator-bank outputs driven by y
/// alone, and the controller banks only read η̂), so it is a feed-forward network of its
/// banks and its poles are the poles of every modal-controller and estimator section:
/// the roots of `z² + a1 z + a2`, whose largest modulus is `√a2` for a complex pair and
/// `(|a1| + √(a1² − 4a2)) / 2` for real roots. Classic banks are not part of the controller.
pub fn outputs_off_spectral_radius(controller: &Controller) -> f64 {
    controller
        .banks
        .iter()
        .filter(|b| b.role != Role::Classic)
        .flat_map(|b| &b.cascade.sections)
        .map(|s| {
            let disc = s.a1 * s.a1 - 4.0 * s.a2;
            if disc < 0.0 {
                s.a2.sqrt()
            } else {
                0.5 * (s.a1.abs() + disc.sqrt())
            }
        })
        .fold(0.0f64, f64::max)
}

/// The controller on its own, loop open (y = 0): the state-space estimator driven by its own
/// drives, `q̂' = F q̂ + B u`, with the modal controllers `f_i = C_i(η̂_i)` in biquad form and
/// `u = D f`, as `A − I`. An observer-based controller need not be stable by itself even
/// when the closed loop is; if its poles are outside the unit circle, its state grows
/// whenever the loop is opened (outputs off, saturation, a watchdog trip).
pub fn controller_alone(
    estimator: &Estimator,
    controllers: &[Cascade],
    drive: &DMatrix<f64>,
) -> DMatrix<f64> {
    let model = &estimator.model;
    let nq = model.state_count();
    let realisations: Vec<StateSpace> = controllers.iter().map(cascade_state_space).collect();
    let n = nq
        + realisations
            .iter()
            .map(|r| r.a_minus_identity.nrows())
            .sum::<usize>();
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (nq, nq))
        .copy_from(&estimator.f_minus_identity);
    let mut f_rows = DMatrix::zeros(controllers.len(), n);
    let mut off = nq;
    for (i, r) in realisations.iter().enumerate() {
        let k = r.a_minus_identity.nrows();
        a.view_mut((off, off), (k, k))
            .copy_from(&r.a_minus_identity);
        for row in 0..k {
            a[(off + row, 2 * i)] += r.b[(row, 0)];
        }
        for j in 0..k {
            f_rows[(i, off + j)] = r.c[(0, j)];
        }
        f_rows[(i, 2 * i)] += r.d[(0, 0)];
        off += k;
    }
    let bu = &model.b * drive * f_rows;
    a.view_mut((0, 0), (nq, n)).add_assign(&bu);
    a
}
