//! The hand's orientation from whichever of its markers are present: the least-squares rotation
//! of the markers' reference configuration onto the current one (Kabsch 1976; Soderkvist &
//! Wedin 1993, the standard rigid-body fit of motion analysis). Any three non-collinear markers
//! shared with the reference give the same frame, so a gap in one marker of four does not switch
//! the hand to another frame definition (and the 6-D task to a jump) the way a frame built from
//! three fixed markers would.

use nalgebra::{Matrix3, Vector3};

/// Reference configuration and scratch space (no allocation per frame).
#[derive(Clone, Debug)]
pub struct HandFrameTracker {
    reference: Vec<Option<Vector3<f64>>>,
    set: bool,
}

/// Shared markers needed, and how far from collinear they must be: the second singular value of
/// the cross-covariance relative to the first (about (spread across / spread along)^2).
const MIN_MARKERS: usize = 3;
const MIN_PLANARITY: f64 = 1e-4;

impl HandFrameTracker {
    /// A tracker of `markers` hand-frame markers.
    pub fn new(markers: usize) -> Self {
        HandFrameTracker {
            reference: vec![None; markers],
            set: false,
        }
    }

    /// Makes `markers` the reference configuration (a static calibration pose), so that every
    /// rotation is taken from it; false (and no reference set) with fewer than three usable
    /// markers or collinear ones.
    pub fn set_reference(&mut self, markers: &[Option<[f64; 3]>]) -> bool {
        let cur = |k: usize| markers.get(k).copied().flatten().map(Vector3::from);
        for (k, r) in self.reference.iter_mut().enumerate() {
            *r = cur(k);
        }
        self.set = kabsch(&self.reference, &cur).is_some();
        if !self.set {
            self.reference.iter_mut().for_each(|r| *r = None);
        }
        self.set
    }

    /// World rotation from the reference configuration (the first frame with three usable
    /// markers) to this frame's; `None` with fewer than three usable shared markers.
    pub fn rotation(&mut self, markers: &[Option<[f64; 3]>]) -> Option<Matrix3<f64>> {
        let cur = |k: usize| markers.get(k).copied().flatten().map(Vector3::from);
        if !self.set {
            let present = (0..self.reference.len())
                .filter(|&k| cur(k).is_some())
                .count();
            if present < MIN_MARKERS {
                return None;
            }
            for (k, r) in self.reference.iter_mut().enumerate() {
                *r = cur(k);
            }
            // The reference must itself be usable (not collinear).
            if kabsch(&self.reference, &cur).is_none() {
                self.reference.iter_mut().for_each(|r| *r = None);
                return None;
            }
            self.set = true;
        }
        kabsch(&self.reference, &cur)
    }
}

/// The rotation R minimising sum |R (r_k - r_mean) - (c_k - c_mean)|^2 over the markers present
/// in both, by the SVD of their cross-covariance (with the reflection case excluded).
fn kabsch(
    reference: &[Option<Vector3<f64>>],
    cur: &dyn Fn(usize) -> Option<Vector3<f64>>,
) -> Option<Matrix3<f64>> {
    let pair = |k: usize| Some((reference[k]?, cur(k)?));
    let mut n = 0.0;
    let (mut cr, mut cc) = (Vector3::zeros(), Vector3::zeros());
    for k in 0..reference.len() {
        if let Some((r, c)) = pair(k) {
            cr += r;
            cc += c;
            n += 1.0;
        }
    }
    if n < MIN_MARKERS as f64 {
        return None;
    }
    cr /= n;
    cc /= n;
    let mut h = Matrix3::zeros();
    for k in 0..reference.len() {
        if let Some((r, c)) = pair(k) {
            h += (r - cr) * (c - cc).transpose();
        }
    }
    let svd = h.svd(true, true);
    let s = svd.singular_values;
    if !(s[0] > 0.0 && s[1] / s[0] > MIN_PLANARITY) {
        return None;
    }
    let (u, v_t) = (svd.u?, svd.v_t?);
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    Some(v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn place(points: &[[f64; 3]], r: &Matrix3<f64>, t: [f64; 3]) -> Vec<Option<[f64; 3]>> {
        points
            .iter()
            .map(|p| Some((r * Vector3::from(*p) + Vector3::from(t)).into()))
            .collect()
    }

    const HAND: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [0.08, 0.01, 0.0],
        [0.02, 0.07, 0.01],
        [0.06, 0.05, 0.02],
    ];

    #[test]
    fn any_three_markers_give_the_same_rotation() {
        let r0 = Rotation3::from_euler_angles(0.2, -0.4, 1.0).into_inner();
        let r1 = Rotation3::from_euler_angles(-0.7, 0.3, 0.1).into_inner();
        let mut t = HandFrameTracker::new(4);
        let first = t.rotation(&place(&HAND, &r0, [0.5, 0.2, 0.9])).unwrap();
        assert!((first - Matrix3::identity()).norm() < 1e-12);
        let moved = place(&HAND, &r1, [0.1, -0.3, 1.2]);
        let want = r1 * r0.transpose();
        for missing in 0..4 {
            let mut m = moved.clone();
            m[missing] = None;
            let got = t.rotation(&m).unwrap();
            assert!((got - want).norm() < 1e-12, "without marker {missing}");
        }
        assert!((t.rotation(&moved).unwrap() - want).norm() < 1e-12);
        let mut two = moved.clone();
        two[0] = None;
        two[1] = None;
        assert!(
            t.rotation(&two).is_none(),
            "two markers give no orientation"
        );
    }

    #[test]
    fn collinear_markers_give_no_orientation() {
        let line = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0]];
        let mut t = HandFrameTracker::new(3);
        assert!(
            t.rotation(&place(&line, &Matrix3::identity(), [0.0; 3]))
                .is_none()
        );
        // ...and the reference waits for a usable frame.
        let ok = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]];
        assert!(
            t.rotation(&place(&ok, &Matrix3::identity(), [0.0; 3]))
                .is_some()
        );
    }

    #[test]
    fn noisy_markers_give_the_least_squares_rotation() {
        // A reflection-free fit: a small marker error moves the rotation by a small angle only.
        let r1 = Rotation3::from_euler_angles(0.3, 0.2, -0.5).into_inner();
        let mut t = HandFrameTracker::new(4);
        t.rotation(&place(&HAND, &Matrix3::identity(), [0.0; 3]))
            .unwrap();
        let mut m = place(&HAND, &r1, [0.0; 3]);
        if let Some(p) = &mut m[2] {
            p[2] += 0.001;
        }
        let got = t.rotation(&m).unwrap();
        assert!((got.determinant() - 1.0).abs() < 1e-12);
        let angle = Rotation3::from_matrix_unchecked(got * r1.transpose()).angle();
        assert!(angle < 0.02, "{angle}");
    }
}
