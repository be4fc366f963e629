//! Marker tracking: every measured landmark drives the solver, as in OpenSim's inverse
//! kinematics (weighted least squares of the marker errors, solved frame by frame; Lu &
//! O'Connor 1999, J Biomech 32:129-134), with the objective's descent in whatever the landmarks
//! leave free (the swivel while the elbow is occluded, every direction but the hand's with a
//! hand-only map).
//!
//! One update solves the damped normal equations of the stacked, weighted task
//!
//! ```text
//! min  sum_l w_l^2 |x_l - p_l(q) - J_l dq|^2 + w_o^2 |e_o - J_w dq|^2 + lambda^2 |dq - z|^2
//! M = J^T W J + lambda^2 I,   dq = M^-1 J^T W e + lambda^2 M^-1 z
//! ```
//!
//! `lambda^2 M^-1 = I - M^-1 J^T W J` is the damped form of the null-space projector
//! `I - J+ J`: it passes the null-space step `z` untouched along directions the landmarks do not
//! see (singular value 0) and scales it by `lambda^2 / (sigma^2 + lambda^2)` along the others,
//! so the objective never fights a landmark it can see and no rank has to be guessed. Working
//! in joint space (8 x 8) keeps the cost fixed whatever the number of landmark rows.

use crate::kinematics::Data;
use crate::model::MAX_DOF;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// What drives the solver after the first frame's fit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Track {
    /// Every measured landmark (elbow, wrist, hand, and the hand's orientation when it is
    /// tracked), weighted by [`TrackWeights`]; the objective resolves what they leave free.
    #[default]
    All,
    /// Only the hand (position, and orientation when tracked): the paper's prediction, where
    /// the objective places the elbow and wrist.
    Hand,
}

impl Track {
    /// The CLI's and the metadata's name: "all" or "hand".
    pub fn as_str(self) -> &'static str {
        match self {
            Track::All => "all",
            Track::Hand => "hand",
        }
    }
}

impl std::str::FromStr for Track {
    type Err = String;
    fn from_str(s: &str) -> Result<Track, String> {
        match s {
            "all" => Ok(Track::All),
            "hand" => Ok(Track::Hand),
            _ => Err(format!("unknown tracking mode {s:?}; use all or hand")),
        }
    }
}

/// Weights of the tracked landmarks in [`Track::All`]: dimensionless on their position errors
/// (m), and m/rad on the hand's orientation error. A weight of 0 leaves that landmark to the
/// objective. Only ratios matter, apart from the damping (`Settings::tracking_damping`, m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackWeights {
    /// The shoulder marker's pull on the chain's base (the glenohumeral centre), which then
    /// floats to fit the other landmarks as well: a shoulder marker on the skin over the
    /// acromion or the greater tuberosity moves against the humerus by centimetres (the
    /// UE_ADL trials' shoulder-to-epicondyle distance varies by up to 31 mm SD within a trial),
    /// so a base pinned to it cannot also pass through the elbow. 0 pins the base to the
    /// shoulder marker, as `Track::Hand` always does.
    pub shoulder: f64,
    /// Weight of the elbow landmark.
    pub elbow: f64,
    /// Weight of the wrist landmark.
    pub wrist: f64,
    /// Weight of the hand landmark.
    pub hand: f64,
    /// Weight (m/rad) of the hand's orientation.
    pub orientation: f64,
    /// m per unit of direction error of the measured `elbow_axis` (the epicondyles): it holds
    /// the humerus's axial rotation.
    pub elbow_axis: f64,
    /// m per unit of direction error of the measured `wrist_axis` (the styloids): it holds
    /// the forearm's pronation, which the three landmark points leave to the hand's
    /// orientation alone.
    pub wrist_axis: f64,
    /// m/rad pulling the hand's axial rotation at the wrist (`wrist_rotation`) toward neutral,
    /// a coordinate task as OpenSim's IK has. The wrist has two degrees of freedom (flexion
    /// and deviation; Kapandji, The Physiology of the Joints, vol. 1): the hand turns about
    /// the forearm's axis by pronation. Without it the damped least squares splits every turn
    /// of the hand between the two near-parallel axes, and `wrist_rotation` sits at its
    /// +-10 deg in 61 % of the corpus's frames (subjects 1-6; 0 % with it).
    pub wrist_twist: f64,
    /// m/rad pulling each forearm and wrist joint toward its angle at the previous frame
    /// (`Track::All`): a frame's turn of 1 rad costs as much as this many metres of landmark
    /// error. Where two postures fit the markers about equally (a joint leaving its range
    /// end), the solve then stays on the nearer one instead of stepping across in one frame.
    pub continuity: f64,
}

impl Default for TrackWeights {
    fn default() -> Self {
        // Chosen on the UE_ADL corpus, subjects 1-6 (`examples/corpus.rs`; README).
        TrackWeights {
            shoulder: 0.1,
            elbow: 1.2,
            wrist: 1.0,
            hand: 2.0,
            orientation: 0.02,
            elbow_axis: 0.0,
            wrist_axis: 0.0,
            // The smallest of 0.01, 0.03, 0.1 that keeps wrist_rotation off its range ends
            // (0.01 leaves it there in 35 % of frames); the tracking errors are unchanged.
            wrist_twist: 0.03,
            continuity: CONTINUITY_DEFAULT,
        }
    }
}

impl TrackWeights {
    /// The weight of the measured axis named `name` (a model axis), 0 for any other.
    pub fn axis(&self, name: &str) -> f64 {
        match name {
            "elbow_axis" => self.elbow_axis,
            "wrist_axis" => self.wrist_axis,
            _ => 0.0,
        }
    }

    /// These weights with some replaced, from `name=value` items separated by commas
    /// (`shoulder`, `elbow`, `wrist`, `hand`, `orientation`, `elbow_axis`,
    /// `wrist_axis`, `wrist_twist`, `continuity`), e.g. `elbow=1,hand=2`;
    /// checked.
    pub fn with(self, text: &str) -> Result<TrackWeights, String> {
        let mut w = self;
        for item in text.split(',').filter(|i| !i.trim().is_empty()) {
            let Some((key, value)) = item.split_once('=') else {
                return Err(format!(
                    "{item:?} is not name=value (names: shoulder, elbow, wrist, hand, orientation, elbow_axis, wrist_axis, wrist_twist, continuity)"
                ));
            };
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| format!("{value:?} is not a number"))?;
            match key.trim() {
                "shoulder" => w.shoulder = v,
                "elbow" => w.elbow = v,
                "wrist" => w.wrist = v,
                "hand" => w.hand = v,
                "orientation" => w.orientation = v,
                "elbow_axis" => w.elbow_axis = v,
                "wrist_axis" => w.wrist_axis = v,
                "wrist_twist" => w.wrist_twist = v,
                "continuity" => w.continuity = v,
                k => {
                    return Err(format!(
                        "unknown landmark {k:?}; use shoulder, elbow, wrist, hand, orientation, elbow_axis, wrist_axis, wrist_twist, continuity"
                    ));
                }
            }
        }
        w.check()?;
        Ok(w)
    }

    /// Checks that every weight is finite and not negative.
    pub fn check(&self) -> Result<(), String> {
        for (name, w) in [
            ("shoulder", self.shoulder),
            ("elbow", self.elbow),
            ("wrist", self.wrist),
            ("hand", self.hand),
            ("orientation", self.orientation),
            ("elbow_axis", self.elbow_axis),
            ("wrist_axis", self.wrist_axis),
            ("wrist_twist", self.wrist_twist),
            ("continuity", self.continuity),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(format!(
                    "tracking weight {name}={w} must be a finite number >= 0"
                ));
            }
        }
        Ok(())
    }
}

/// `TrackWeights::continuity`'s default, the smallest of 0.005, 0.01, 0.02, 0.05 after which
/// no trial of the UE_ADL corpus's subjects 1-6 calibrated on its static trial steps by more
/// than 5 deg between two frames (13, 11, 6, 0, 0 of 240; 59, 56, 30, 5, 0 on the first frame),
/// with the tracking errors unchanged to 0.1 mm (checked on subjects 7-8: 8 -> 0 and 14 -> 3 of
/// 80; README, "Continuous angles").
const CONTINUITY_DEFAULT: f64 = 0.02;

/// `$f::<J, M>$args` for every `J` in 0..12, in order, returning `None` from the caller where
/// one gives false (`J >= M` gives true at once): the outer loops of the triangular sweeps
/// written out, so that every inner loop has a length known at compile time and unrolls (LLVM
/// leaves a loop nest whose inner bound is the outer index rolled up).
macro_rules! each_index {
    ($f:ident::<$m:ident>$args:tt) => {
        each_index!(@ $f $m $args 0 1 2 3 4 5 6 7 8 9 10 11)
    };
    // Calls whose result is not a success.
    (do $f:ident::<$m:ident>$args:tt) => {
        each_index!(@do $f $m $args 0 1 2 3 4 5 6 7 8 9 10 11)
    };
    (@do $f:ident $m:ident $args:tt $($j:literal)*) => {
        $( $f::<$j, $m>$args; )*
    };
    (@ $f:ident $m:ident $args:tt $($j:literal)*) => {
        $(
            if !$f::<$j, $m>$args {
                return None;
            }
        )*
    };
}

/// Unknowns of the tracking least squares: the joints, then the base's translation.
const NX: usize = MAX_DOF + 3;

/// The normal equations `J^T W J dx = J^T W e` of a stacked task, accumulated one 3-row block
/// at a time (a landmark's position, or the hand's orientation), over the joints and, when the
/// base floats, its translation (base frame; every point moves with it). The joints held at a
/// range end are chosen at the solve, so one accumulation serves every active set.
#[derive(Clone, Copy, Debug)]
pub struct NormalEquations {
    /// The upper triangle of `J^T W J`, row by row (`u[i][j]`, `i <= j`): plain arrays, so the
    /// hot loops index without bounds checks. The lower triangle is scratch, never read.
    u: [[f64; NX]; NX],
    b: [f64; NX],
    n: usize,
}

impl NormalEquations {
    /// Empty equations over `n` joints (at most `MAX_DOF`) and the base's translation.
    pub fn new(n: usize) -> NormalEquations {
        NormalEquations {
            u: [[0.0; NX]; NX],
            b: [0.0; NX],
            n: n.min(MAX_DOF),
        }
    }

    /// Adds the block `w (e - J dq - T db)`: J given by its joint columns (`None` = a point
    /// fixed in the base), T = I when `moves_with_base` (a point) and 0 otherwise (an
    /// orientation).
    pub fn add(
        &mut self,
        cols: Option<&[Vector3<f64>; MAX_DOF]>,
        moves_with_base: bool,
        e: &Vector3<f64>,
        w: f64,
    ) {
        match cols {
            Some(cols) => {
                let n = self.n.min(MAX_DOF);
                let last = cols[..n]
                    .iter()
                    .rposition(|c| *c != Vector3::zeros())
                    .map_or(0, |i| i + 1);
                self.add_leading(cols, last, moves_with_base, e, w);
            }
            None => self.add_base(moves_with_base, e, w * w),
        }
    }

    /// `add` of a block whose columns past the first `last` are zero (a point on the upper arm
    /// has no column past its joint: those products are zeros and adding them changes
    /// nothing, so they are not formed).
    pub fn add_leading(
        &mut self,
        cols: &[Vector3<f64>; MAX_DOF],
        last: usize,
        moves_with_base: bool,
        e: &Vector3<f64>,
        w: f64,
    ) {
        let w2 = w * w;
        if w2 == 0.0 {
            return;
        }
        self.add_columns(|j| cols[j], last, moves_with_base, e, w2);
    }

    /// `add_leading` of the block of a point `p` (base frame) moving with joint frame `joint`
    /// (`None`: the base), its columns `z_j x (p - o_j)` (`point_jacobian`'s) formed as they
    /// are accumulated.
    pub fn add_point(
        &mut self,
        data: &Data,
        joint: Option<usize>,
        p: &Vector3<f64>,
        moves_with_base: bool,
        e: &Vector3<f64>,
        w: f64,
    ) {
        let w2 = w * w;
        if w2 == 0.0 {
            return;
        }
        let last = joint.map_or(0, |j| j + 1).min(data.n);
        let column = |j: usize| data.axis[j].cross(&(p - data.origin[j]));
        self.add_columns(column, last, moves_with_base, e, w2);
    }

    /// `add_leading` of the block of the orientation of joint frame `joint` (`None`: the
    /// base), its columns the joints' axes (`angular_jacobian`'s); the base does not turn it.
    pub fn add_rotation(&mut self, data: &Data, joint: Option<usize>, e: &Vector3<f64>, w: f64) {
        let w2 = w * w;
        if w2 == 0.0 {
            return;
        }
        let last = joint.map_or(0, |j| j + 1).min(data.n);
        self.add_columns(|j| data.axis[j], last, false, e, w2);
    }

    /// The block's terms for its first `last` columns (`column(j)`) and the base's.
    #[inline(always)]
    fn add_columns(
        &mut self,
        column: impl Fn(usize) -> Vector3<f64>,
        last: usize,
        moves_with_base: bool,
        e: &Vector3<f64>,
        w2: f64,
    ) {
        // One copy per width, as `cholesky_solve`: the rows' loops then have fixed lengths.
        macro_rules! sized {
            ($($k:literal)*) => {
                match last.min(self.n.min(MAX_DOF)) {
                    $($k => self.add_sized::<$k>(&column, moves_with_base, e, w2),)*
                    _ => {}
                }
            };
        }
        const _: () = assert!(MAX_DOF == 12);
        sized!(1 2 3 4 5 6 7 8 9 10 11 12);
        self.add_base(moves_with_base, e, w2);
    }

    /// The block's terms on the base's unknowns alone (its columns are the unit vectors).
    #[inline]
    fn add_base(&mut self, moves_with_base: bool, e: &Vector3<f64>, w2: f64) {
        if w2 == 0.0 || !moves_with_base {
            return;
        }
        for k in 0..3 {
            self.b[MAX_DOF + k] += w2 * e[k];
            self.u[MAX_DOF + k][MAX_DOF + k] += w2;
        }
    }

    /// The joint terms of `add_leading` for `L` leading columns, the columns' coordinates in
    /// three arrays: with `L` fixed the loops unroll. Each entry's arithmetic is the one a
    /// nalgebra dot gives: `(w2 c_i) . c_j` summed x, y, then z.
    #[inline(always)]
    fn add_sized<const L: usize>(
        &mut self,
        column: &impl Fn(usize) -> Vector3<f64>,
        moves_with_base: bool,
        e: &Vector3<f64>,
        w2: f64,
    ) {
        let mut cx = [0.0; L];
        let mut cy = [0.0; L];
        let mut cz = [0.0; L];
        for j in 0..L {
            let c = column(j);
            cx[j] = c.x;
            cy[j] = c.y;
            cz[j] = c.z;
        }
        // The weighted columns and the right-hand side over contiguous arrays (they pair up
        // into vector operations); the same products and sums as row by row.
        let mut wx = [0.0; L];
        let mut wy = [0.0; L];
        let mut wz = [0.0; L];
        for i in 0..L {
            (wx[i], wy[i], wz[i]) = (w2 * cx[i], w2 * cy[i], w2 * cz[i]);
        }
        for i in 0..L {
            self.b[i] += wx[i] * e.x + wy[i] * e.y + wz[i] * e.z;
        }
        let c = (&cx, &cy, &cz);
        let w = (&wx, &wy, &wz);
        each_index!(do add_row::<L>(self, c, w, moves_with_base));
    }

    /// `add` of a one-row coordinate task on joint `j` alone (column x, error (e, 0, 0)):
    /// `add`'s terms exactly, without its zeros.
    pub fn add_coordinate(&mut self, j: usize, e: f64, w: f64) {
        let w2 = w * w;
        if w2 != 0.0 && j < self.n.min(MAX_DOF) {
            self.b[j] += w2 * e;
            self.u[j][j] += w2;
        }
    }

    /// Entry (i, j) of the symmetric `J^T W J`, from the upper triangle `add` fills.
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        if i <= j { self.u[i][j] } else { self.u[j][i] }
    }

    /// The damped step `M^-1 J^T W e + lambda^2 M^-1 z`, `M = J^T W J + lambda^2 I` (see the
    /// module docs): the joints' step and, when `free_base`, the base's translation (the
    /// null-space step `z` is the joints' only). A joint with `fixed[j] = Some(v)` takes the
    /// step `v` (0 holds it; a clamp to its range end is the distance there) and the others
    /// solve what is left. `None` if `lambda` is not positive or the factorisation fails.
    pub fn solve(
        &self,
        lambda: f64,
        z: Option<&[f64; MAX_DOF]>,
        fixed: &[Option<f64>; MAX_DOF],
        free_base: bool,
    ) -> Option<([f64; MAX_DOF], Vector3<f64>)> {
        if !(lambda > 0.0 && lambda.is_finite()) {
            return None;
        }
        let l2 = lambda * lambda;
        let n = self.n.min(MAX_DOF);
        if fixed[..n].iter().all(Option::is_none) {
            // No joint held (the usual update): one copy per size, loops of fixed length.
            macro_rules! sized {
                ($($k:literal)*) => {
                    match n {
                        $($k => return self.solve_free::<$k>(l2, z, free_base),)*
                        _ => {}
                    }
                };
            }
            const _: () = assert!(MAX_DOF == 12);
            sized!(1 2 3 4 5 6 7 8 9 10 11 12);
        }
        self.solve_held(l2, z, fixed, free_base)
    }

    /// `solve` with some joints held (`fixed`), the free ones solved for what the held steps
    /// leave; `l2` is lambda^2.
    fn solve_held(
        &self,
        l2: f64,
        z: Option<&[f64; MAX_DOF]>,
        fixed: &[Option<f64>; MAX_DOF],
        free_base: bool,
    ) -> Option<([f64; MAX_DOF], Vector3<f64>)> {
        let n = self.n.min(MAX_DOF);
        let p = Partition::of(fixed, n);
        let (inv_d, rb) = self.base_pivots(&p, l2, free_base);
        let mut a = [[0.0; MAX_DOF]; MAX_DOF];
        let mut r = [0.0; MAX_DOF];
        let mut g = [[0.0; 3]; MAX_DOF];
        self.held_system(
            &p,
            l2,
            z,
            (&inv_d, &rb),
            free_base,
            (&mut a, &mut r, &mut g),
        );
        let m = p.m;
        cholesky_solve(&mut a, &mut r, m)?;
        let mut dq = [0.0; MAX_DOF];
        dq[..n].copy_from_slice(&p.x[..n]);
        for q in 0..m {
            dq[p.idx[q]] = r[q];
        }
        let db = if free_base {
            base_step(&rb, &g[..m], &r[..m], &inv_d)
        } else {
            Vector3::zeros()
        };
        Some((dq, db))
    }

    /// The base's block of `M` is diagonal (`add` fills only its diagonal: the base's columns
    /// are unit vectors), so the base is eliminated exactly (its Schur complement) and only
    /// the free joints are factored: 8 unknowns, not 11, whichever joints are held. Returns
    /// the base's inverse pivots and its right-hand side less the held steps (zeros without
    /// a free base).
    #[inline(always)]
    fn base_pivots(&self, p: &Partition, l2: f64, free_base: bool) -> ([f64; 3], [f64; 3]) {
        let mut inv_d = [0.0; 3];
        let mut rb = [0.0; 3];
        if free_base {
            for k in 0..3 {
                let c = MAX_DOF + k;
                inv_d[k] = 1.0 / (self.u[c][c] + l2);
                let mut v = self.b[c];
                for &j in &p.held[..p.h] {
                    v -= self.u[j][c] * p.x[j];
                }
                rb[k] = v;
            }
        }
        (inv_d, rb)
    }

    /// The free joints' system (lower triangle of `a`, right-hand side `r`), with the held
    /// steps and the base moved to the right-hand side; `g` gets the free joints' coupling to
    /// the base.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn held_system(
        &self,
        p: &Partition,
        l2: f64,
        z: Option<&[f64; MAX_DOF]>,
        (inv_d, rb): (&[f64; 3], &[f64; 3]),
        free_base: bool,
        (a, r, g): (
            &mut [[f64; MAX_DOF]; MAX_DOF],
            &mut [f64; MAX_DOF],
            &mut [[f64; 3]; MAX_DOF],
        ),
    ) {
        let (idx, m) = (&p.idx, p.m);
        // The joints' coupling to the base, scaled by the base's inverse pivots.
        let coupling = |i: usize| -> ([f64; 3], [f64; 3]) {
            let g = [
                self.u[i][MAX_DOF],
                self.u[i][MAX_DOF + 1],
                self.u[i][MAX_DOF + 2],
            ];
            (g, [g[0] * inv_d[0], g[1] * inv_d[1], g[2] * inv_d[2]])
        };
        let mut gs = [[0.0; 3]; MAX_DOF];
        if free_base {
            for q in 0..m {
                (g[q], gs[q]) = coupling(idx[q]);
            }
        }
        for q in 0..m {
            let i = idx[q];
            let mut rhs = self.b[i];
            if let Some(z) = z {
                rhs += l2 * z[i];
            }
            for &j in &p.held[..p.h] {
                rhs -= self.at(i, j) * p.x[j];
            }
            if free_base {
                rhs -= gs[q][0] * rb[0] + gs[q][1] * rb[1] + gs[q][2] * rb[2];
            }
            r[q] = rhs;
            // idx ascends, so j <= i here: the upper triangle's (j, i).
            let row = &mut a[q];
            if free_base {
                let c = gs[q];
                for k in 0..=q {
                    row[k] = self.u[idx[k]][i] - (c[0] * g[k][0] + c[1] * g[k][1] + c[2] * g[k][2]);
                }
            } else {
                for k in 0..=q {
                    row[k] = self.u[idx[k]][i];
                }
            }
            row[q] += l2;
        }
    }

    /// `solve` with every one of the `N` joints free: the same arithmetic in the same order
    /// (so the same bits), without the index maps.
    #[inline(always)]
    fn solve_free<const N: usize>(
        &self,
        l2: f64,
        z: Option<&[f64; MAX_DOF]>,
        free_base: bool,
    ) -> Option<([f64; MAX_DOF], Vector3<f64>)> {
        let mut inv_d = [0.0; 3];
        let mut rb = [0.0; 3];
        let mut g = [[0.0; 3]; N];
        // The coupling scaled by the base's inverse pivots, by coordinate (contiguous over
        // the joints, so a row of the system is built two entries at a time).
        let mut gs = [[0.0; N]; 3];
        if free_base {
            for k in 0..3 {
                let c = MAX_DOF + k;
                inv_d[k] = 1.0 / (self.u[c][c] + l2);
                rb[k] = self.b[c];
            }
            for p in 0..N {
                let u = &self.u[p];
                g[p] = [u[MAX_DOF], u[MAX_DOF + 1], u[MAX_DOF + 2]];
                for k in 0..3 {
                    gs[k][p] = g[p][k] * inv_d[k];
                }
            }
        }
        let mut a = [[0.0; N]; N];
        let mut r = [0.0; N];
        for p in 0..N {
            let mut rhs = self.b[p];
            if let Some(z) = z {
                rhs += l2 * z[p];
            }
            if free_base {
                rhs -= gs[0][p] * rb[0] + gs[1][p] * rb[1] + gs[2][p] * rb[2];
            }
            r[p] = rhs;
        }
        let rows = FreeRows {
            u: &self.u,
            l2,
            base: free_base.then_some((&g, &gs)),
        };
        each_index!(free_row::<N>(&rows, &mut a));
        cholesky_solve_sized::<N>(&mut a, &mut r)?;
        let mut dq = [0.0; MAX_DOF];
        dq[..N].copy_from_slice(&r[..N]);
        let db = if free_base {
            base_step(&rb, &g[..N], &r[..N], &inv_d)
        } else {
            Vector3::zeros()
        };
        Some((dq, db))
    }

    /// The damped objective's slope along joint `j`'s step at (`dq`, `db`): positive where
    /// a smaller step would lower it. A joint held at its upper range end is released where
    /// this is positive, one at its lower end where it is negative (the sign of its
    /// multiplier).
    pub fn slope(
        &self,
        j: usize,
        dq: &[f64; MAX_DOF],
        db: &Vector3<f64>,
        lambda: f64,
        z: Option<&[f64; MAX_DOF]>,
    ) -> f64 {
        if j >= self.n {
            return 0.0;
        }
        let mut g = -self.b[j] + lambda * lambda * (dq[j] - z.map_or(0.0, |z| z[j]));
        for (k, d) in dq.iter().enumerate().take(self.n) {
            g += self.at(j, k) * d;
        }
        for k in 0..3 {
            g += self.at(j, MAX_DOF + k) * db[k];
        }
        g
    }
}

/// Row `I` of `NormalEquations::add_sized` (`I < L`).
#[inline(always)]
#[allow(clippy::type_complexity)]
fn add_row<const I: usize, const L: usize>(
    ne: &mut NormalEquations,
    (cx, cy, cz): (&[f64; L], &[f64; L], &[f64; L]),
    (wx, wy, wz): (&[f64; L], &[f64; L], &[f64; L]),
    moves_with_base: bool,
) {
    if I >= L {
        return;
    }
    let (wx, wy, wz) = (wx[I], wy[I], wz[I]);
    let row = &mut ne.u[I];
    // From the even column at or below the diagonal: the entries then pair up into two-wide
    // vector operations. The one below the diagonal this adds to is never read.
    for j in I & !1..L {
        row[j] += wx * cx[j] + wy * cy[j] + wz * cz[j];
    }
    if moves_with_base {
        row[MAX_DOF] += wx;
        row[MAX_DOF + 1] += wy;
        row[MAX_DOF + 2] += wz;
    }
}

/// What `solve_free` builds its rows from.
struct FreeRows<'a, const N: usize> {
    u: &'a [[f64; NX]; NX],
    l2: f64,
    /// The joints' coupling to the base and that scaled by its inverse pivots (by
    /// coordinate), when the base floats.
    #[allow(clippy::type_complexity)]
    base: Option<(&'a [[f64; 3]; N], &'a [[f64; N]; 3])>,
}

/// Row `Q` of `solve_free`'s system, its upper triangle (entries `Q..N`, as `u` holds them).
#[inline(always)]
fn free_row<const Q: usize, const N: usize>(f: &FreeRows<'_, N>, a: &mut [[f64; N]; N]) -> bool {
    if Q >= N {
        return true;
    }
    let row = &mut a[Q];
    let u = &f.u[Q];
    match f.base {
        Some((g, gs)) => {
            let c = g[Q];
            for p in Q..N {
                row[p] = u[p] - (gs[0][p] * c[0] + gs[1][p] * c[1] + gs[2][p] * c[2]);
            }
        }
        None => row[Q..N].copy_from_slice(&u[Q..N]),
    }
    row[Q] += f.l2;
    true
}

/// Solves `A x = r` in place for the symmetric positive definite leading `m` x `m` block of `a`
/// (its lower triangle is read); `r` becomes x. Written here because the active set, and with
/// it the system's size, changes from solve to solve: nalgebra's static Cholesky would factor
/// every one of the `MAX_DOF` rows, identity rows included. `None` if not positive definite.
fn cholesky_solve(
    a: &mut [[f64; MAX_DOF]; MAX_DOF],
    r: &mut [f64; MAX_DOF],
    m: usize,
) -> Option<()> {
    // One copy per size: with the size known at compile time the short triangular loops
    // unroll. The arithmetic, and its order, is the same for every size.
    macro_rules! sized {
        ($($k:literal)*) => {
            match m {
                $($k => cholesky_solve_leading::<$k>(a, r),)*
                _ => None,
            }
        };
    }
    const _: () = assert!(MAX_DOF == 12);
    sized!(0 1 2 3 4 5 6 7 8 9 10 11 12)
}

/// `cholesky_solve` of the leading `M` x `M` block, copied out (as its upper triangle) and
/// back.
#[inline(always)]
fn cholesky_solve_leading<const M: usize>(
    a: &mut [[f64; MAX_DOF]; MAX_DOF],
    r: &mut [f64; MAX_DOF],
) -> Option<()> {
    let mut am = [[0.0; M]; M];
    let mut rm = [0.0; M];
    for i in 0..M {
        for k in 0..=i {
            am[k][i] = a[i][k];
        }
    }
    rm.copy_from_slice(&r[..M]);
    cholesky_solve_sized::<M>(&mut am, &mut rm)?;
    r[..M].copy_from_slice(&rm);
    Some(())
}

/// Solves `A x = r` in place for the symmetric positive definite `a`, of which the upper
/// triangle is read and overwritten by the factor's transpose (`L[i][k]` at `a[k][i]`: the
/// entries a column of the factor needs then lie along rows, two to a vector operation); `r`
/// becomes x. Every entry is the sum, in the same order, of a left-looking factorisation
/// stored below the diagonal.
#[inline(always)]
fn cholesky_solve_sized<const M: usize>(a: &mut [[f64; M]; M], r: &mut [f64; M]) -> Option<()> {
    // One division per row (its inverse pivot), not one per element: the substitutions are
    // chains of dependent operations, and a division's latency is many multiplications'.
    let mut inv = [0.0; M];
    each_index!(cholesky_column::<M>(a, &mut inv));
    each_index!(forward_row::<M>(a, r, &inv));
    each_index!(backward_row::<M>(a, r, &inv));
    Some(())
}

/// Column `J` of the factor (`J < M`), row `J` of `a`; false if the pivot is not positive.
#[inline(always)]
fn cholesky_column<const J: usize, const M: usize>(
    a: &mut [[f64; M]; M],
    inv: &mut [f64; M],
) -> bool {
    if J >= M {
        return true;
    }
    let (done, rest) = a.split_at_mut(J);
    let row = &mut rest[0];
    let mut d = row[J];
    for k in 0..J {
        d -= done[k][J] * done[k][J];
    }
    if !(d > 0.0 && d.is_finite()) {
        return false;
    }
    let il = 1.0 / d.sqrt();
    inv[J] = il;
    // L[i][J] = (A[i][J] - sum_k L[i][k] L[J][k]) / L[J][J], the k in order, for every i at once.
    for k in 0..J {
        let l = done[k][J];
        for i in J + 1..M {
            row[i] -= done[k][i] * l;
        }
    }
    for v in row.iter_mut().skip(J + 1) {
        *v *= il;
    }
    true
}

/// Row `I` of the forward substitution `L y = r`.
#[inline(always)]
fn forward_row<const I: usize, const M: usize>(
    a: &[[f64; M]; M],
    r: &mut [f64; M],
    inv: &[f64; M],
) -> bool {
    if I < M {
        let mut v = r[I];
        for k in 0..I {
            v -= a[k][I] * r[k];
        }
        r[I] = v * inv[I];
    }
    true
}

/// Row `M - 1 - I` of the backward substitution `L^T x = y` (the rows in reverse).
#[inline(always)]
fn backward_row<const I: usize, const M: usize>(
    a: &[[f64; M]; M],
    r: &mut [f64; M],
    inv: &[f64; M],
) -> bool {
    if I < M {
        let i = M - 1 - I;
        let mut v = r[i];
        for k in i + 1..M {
            v -= a[i][k] * r[k];
        }
        r[i] = v * inv[i];
    }
    true
}

/// The joints a `solve` holds and the free ones, each ascending, with the held ones' steps.
struct Partition {
    /// The held joints' steps (0 elsewhere).
    x: [f64; MAX_DOF],
    /// The free joints, `m` of them.
    idx: [usize; MAX_DOF],
    m: usize,
    /// The held joints, `h` of them.
    held: [usize; MAX_DOF],
    h: usize,
}

impl Partition {
    #[inline(always)]
    fn of(fixed: &[Option<f64>; MAX_DOF], n: usize) -> Partition {
        let mut p = Partition {
            x: [0.0; MAX_DOF],
            idx: [0; MAX_DOF],
            m: 0,
            held: [0; MAX_DOF],
            h: 0,
        };
        for i in 0..n {
            match fixed[i] {
                Some(v) => {
                    p.x[i] = v;
                    p.held[p.h] = i;
                    p.h += 1;
                }
                None => {
                    p.idx[p.m] = i;
                    p.m += 1;
                }
            }
        }
        p
    }
}

/// The base's step from the joints' (`r`): the base rows' right-hand side `rb` less the
/// coupling `g` with each joint, over the base's diagonal (`inv_d`, its inverse).
fn base_step(rb: &[f64; 3], g: &[[f64; 3]], r: &[f64], inv_d: &[f64; 3]) -> Vector3<f64> {
    let mut db = Vector3::zeros();
    for k in 0..3 {
        let mut v = rb[k];
        for (gp, rp) in g.iter().zip(r) {
            v -= gp[k] * rp;
        }
        db[k] = v * inv_d[k];
    }
    db
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn columns(seed: u64, n: usize, blocks: usize) -> Vec<[Vector3<f64>; MAX_DOF]> {
        let mut s = seed;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 2001) as f64 / 1000.0 - 1.0
        };
        (0..blocks)
            .map(|_| {
                let mut c = [Vector3::zeros(); MAX_DOF];
                for col in c.iter_mut().take(n) {
                    *col = Vector3::new(next(), next(), next());
                }
                c
            })
            .collect()
    }

    /// The stacked, weighted Jacobian as a dense matrix, for an independent SVD.
    fn dense(blocks: &[[Vector3<f64>; MAX_DOF]], w: &[f64], n: usize) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(3 * blocks.len(), n);
        for (b, cols) in blocks.iter().enumerate() {
            for c in 0..n {
                for r in 0..3 {
                    j[(3 * b + r, c)] = w[b] * cols[c][r];
                }
            }
        }
        j
    }

    #[test]
    fn overdetermined_task_gives_the_weighted_least_squares_step() {
        // Four landmark blocks (12 rows) on 8 joints: the step is the weighted LS solution
        // (J^T W J)^-1 J^T W e, checked against nalgebra's SVD pseudo-inverse.
        let n = 8;
        let blocks = columns(5, n, 4);
        let w = [1.0, 2.0, 0.5, 1.5];
        let es = [
            Vector3::new(0.01, -0.02, 0.005),
            Vector3::new(-0.004, 0.01, 0.02),
            Vector3::new(0.0, 0.003, -0.01),
            Vector3::new(0.02, 0.0, 0.001),
        ];
        let mut ne = NormalEquations::new(n);
        for (k, cols) in blocks.iter().enumerate() {
            ne.add(Some(cols), false, &es[k], w[k]);
        }
        let (dq, _) = ne.solve(1e-7, None, &[None; MAX_DOF], false).unwrap();
        let j = dense(&blocks, &w, n);
        let mut e = nalgebra::DVector::zeros(12);
        for k in 0..4 {
            for r in 0..3 {
                e[3 * k + r] = w[k] * es[k][r];
            }
        }
        let want = j.clone().pseudo_inverse(1e-12).unwrap() * e;
        for c in 0..n {
            assert!(
                (dq[c] - want[c]).abs() < 1e-9,
                "{c}: {} vs {}",
                dq[c],
                want[c]
            );
        }
    }

    #[test]
    fn null_space_step_passes_where_the_landmarks_are_blind_and_not_elsewhere() {
        // Two blocks (6 rows) on 8 joints: a 2-D null space. The damped projector lambda^2 M^-1
        // equals I - J+ J up to (lambda / sigma)^2 on the seen directions.
        let n = 8;
        let blocks = columns(9, n, 2);
        let w = [1.0, 1.0];
        let mut ne = NormalEquations::new(n);
        for cols in &blocks {
            ne.add(Some(cols), false, &Vector3::zeros(), 1.0);
        }
        let z: [f64; MAX_DOF] = std::array::from_fn(|i| 0.05 * i as f64 - 0.2);
        let lambda = 1e-3;
        let (dq, _) = ne.solve(lambda, Some(&z), &[None; MAX_DOF], false).unwrap();
        let j = dense(&blocks, &w, n);
        let svd = j.clone().svd(false, false);
        let smin = svd
            .singular_values
            .iter()
            .copied()
            .filter(|s| *s > 1e-9)
            .fold(f64::INFINITY, f64::min);
        let zv = nalgebra::DVector::from_column_slice(&z[..n]);
        let proj = &zv - j.clone().pseudo_inverse(1e-12).unwrap() * (&j * &zv);
        let tol = (lambda / smin).powi(2) * zv.norm() * 2.0 + 1e-12;
        for c in 0..n {
            assert!(
                (dq[c] - proj[c]).abs() < tol,
                "{c}: {} vs {}",
                dq[c],
                proj[c]
            );
        }
        // It moves no landmark (to the same order) and is not the zero step.
        let moved = &j * nalgebra::DVector::from_column_slice(&dq[..n]);
        assert!(moved.norm() < tol * 10.0, "{}", moved.norm());
        assert!(proj.norm() > 0.05);
    }

    #[test]
    fn held_joints_take_their_step_and_the_rest_still_solve_the_task() {
        let n = 8;
        let blocks = columns(21, n, 1);
        let e = Vector3::new(0.01, 0.02, -0.01);
        let mut fixed = [None; MAX_DOF];
        fixed[1] = Some(0.0);
        fixed[4] = Some(0.003);
        let mut ne = NormalEquations::new(n);
        ne.add(Some(&blocks[0]), false, &e, 1.0);
        let z = [0.3; MAX_DOF];
        let (dq, db) = ne.solve(1e-6, Some(&z), &fixed, false).unwrap();
        assert_eq!((dq[1], dq[4]), (0.0, 0.003));
        let got: Vector3<f64> = (0..n).map(|c| blocks[0][c] * dq[c]).sum();
        assert!((got - e).norm() < 1e-8, "{got} vs {e}");
        // The slope is the objective's derivative (central differences), zero on the free
        // joints at the solution.
        let lambda = 1e-6;
        let f = |dq: &[f64; MAX_DOF]| {
            let p: Vector3<f64> = (0..n).map(|c| blocks[0][c] * dq[c]).sum();
            0.5 * (e - p).norm_squared()
                + 0.5 * lambda * lambda * (0..n).map(|c| (dq[c] - z[c]).powi(2)).sum::<f64>()
        };
        for j in 0..n {
            let h = 1e-6;
            let (mut up, mut down) = (dq, dq);
            up[j] += h;
            down[j] -= h;
            let fd = (f(&up) - f(&down)) / (2.0 * h);
            let g = ne.slope(j, &dq, &db, lambda, Some(&z));
            assert!((g - fd).abs() < 1e-7, "joint {j}: slope {g} vs {fd}");
            if fixed[j].is_none() {
                assert!(g.abs() < 1e-9, "joint {j}: {g}");
            }
        }
    }

    #[test]
    fn a_floating_base_takes_the_common_translation_of_every_point() {
        // Three points that all need the same shift d, and a base point (the shoulder) that
        // needs it too: the base translation takes it all and the joints stay.
        let n = 8;
        let blocks = columns(33, n, 3);
        let d = Vector3::new(0.004, -0.01, 0.006);
        let free = [None; MAX_DOF];
        let mut ne = NormalEquations::new(n);
        for cols in &blocks {
            ne.add(Some(cols), true, &d, 1.0);
        }
        ne.add(None, true, &d, 0.5);
        let (dq, db) = ne.solve(1e-7, None, &free, true).unwrap();
        assert!((db - d).norm() < 1e-9, "{db}");
        assert!(dq.iter().all(|x| x.abs() < 1e-9), "{dq:?}");
        // With the base fixed, the joints do what they can and the base does not move.
        let (dq, db) = ne.solve(1e-7, None, &free, false).unwrap();
        assert_eq!(db, Vector3::zeros());
        assert!(dq.iter().any(|x| x.abs() > 1e-4));
    }

    #[test]
    fn a_coordinate_task_equals_its_three_row_block_to_the_bit() {
        // `add_coordinate` skips the block's zero products: the equations, and so the step,
        // must be exactly those of the 3-row block with column x on joint 7 alone.
        let n = 8;
        let blocks = columns(41, n, 2);
        let mut full = NormalEquations::new(n);
        let mut direct = NormalEquations::new(n);
        for (k, cols) in blocks.iter().enumerate() {
            let e = Vector3::new(0.01, -0.02, 0.03) * (k + 1) as f64;
            full.add(Some(cols), true, &e, 1.5);
            direct.add(Some(cols), true, &e, 1.5);
        }
        let mut c = [Vector3::zeros(); MAX_DOF];
        c[7] = Vector3::x();
        full.add(Some(&c), false, &Vector3::new(-0.3, 0.0, 0.0), 0.03);
        direct.add_coordinate(7, -0.3, 0.03);
        let free = [None; MAX_DOF];
        let a = full.solve(0.005, None, &free, true).unwrap();
        let b = direct.solve(0.005, None, &free, true).unwrap();
        assert_eq!(a, b);
        assert_eq!(full.b, direct.b);
        assert_ne!(a.0[7], 0.0);
    }

    #[test]
    fn zero_or_invalid_damping_is_refused() {
        let ne = NormalEquations::new(8);
        let free = [None; MAX_DOF];
        assert!(ne.solve(0.0, None, &free, true).is_none());
        assert!(ne.solve(f64::NAN, None, &free, true).is_none());
    }

    #[test]
    fn weights_are_replaced_by_name_and_checked() {
        let w = TrackWeights::default()
            .with(" elbow=3, orientation=0.5,")
            .unwrap();
        assert_eq!((w.elbow, w.orientation), (3.0, 0.5));
        assert_eq!(w.hand, TrackWeights::default().hand);
        assert!(
            TrackWeights::default()
                .with("knee=1")
                .unwrap_err()
                .contains("knee")
        );
        assert!(TrackWeights::default().with("elbow").is_err());
        assert!(TrackWeights::default().with("elbow=x").is_err());
        assert!(TrackWeights::default().with("hand=-2").is_err());
    }

    #[test]
    fn weights_must_be_finite_and_not_negative() {
        assert!(TrackWeights::default().check().is_ok());
        let bad = TrackWeights {
            wrist: -1.0,
            ..TrackWeights::default()
        };
        assert!(bad.check().unwrap_err().contains("wrist=-1"));
        let bad = TrackWeights {
            hand: f64::INFINITY,
            ..TrackWeights::default()
        };
        assert!(bad.check().is_err());
    }
}
