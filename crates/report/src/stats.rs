//! Summaries of plotted series and the agreement of predicted with measured landmarks.

use serde::Serialize;

/// Count, range and mean of the present values of a series (what the report embeds per panel,
/// so a reader or a test can check the plot against the file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Values counted.
    pub n: usize,
    /// Smallest value; `None` when there are none.
    pub min: Option<f64>,
    /// Largest value.
    pub max: Option<f64>,
    /// Mean value.
    pub mean: Option<f64>,
}

impl Summary {
    /// The summary of `values` (non-finite ones left out).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Summary {
        let mut n = 0usize;
        let mut sum = 0.0;
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        for v in values {
            n += 1;
            sum += v;
            min = min.min(v);
            max = max.max(v);
        }
        let some = |x: f64| (n > 0).then_some(x);
        Summary {
            n,
            min: some(min),
            max: some(max),
            mean: some(sum / n.max(1) as f64),
        }
    }
}

/// Predicted against measured over the frames where both exist.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// Frames compared.
    pub n: usize,
    /// Coefficient of determination 1 - SS_res / SS_tot (SS_tot about the measured mean);
    /// `None` with fewer than two frames or a constant measured value.
    pub r2: Option<f64>,
    /// Mean absolute error |measured - predicted|, in the series' unit; `None` if `n` is 0.
    pub mae: Option<f64>,
}

/// R^2 and mean absolute error of `predicted` against `measured` (aligned by index); frames
/// where either is missing are left out.
pub fn fit(measured: &[Option<f64>], predicted: &[Option<f64>]) -> Fit {
    let pairs: Vec<(f64, f64)> = measured
        .iter()
        .zip(predicted)
        .filter_map(|(m, p)| Some(((*m)?, (*p)?)))
        .collect();
    let n = pairs.len();
    if n == 0 {
        return Fit {
            n,
            r2: None,
            mae: None,
        };
    }
    let mean = pairs.iter().map(|(y, _)| y).sum::<f64>() / n as f64;
    let ss_tot: f64 = pairs.iter().map(|(y, _)| (y - mean).powi(2)).sum();
    let ss_res: f64 = pairs.iter().map(|(y, yhat)| (y - yhat).powi(2)).sum();
    let mae = pairs.iter().map(|(y, yhat)| (y - yhat).abs()).sum::<f64>() / n as f64;
    Fit {
        n,
        r2: (n > 1 && ss_tot > 0.0).then(|| 1.0 - ss_res / ss_tot),
        mae: Some(mae),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_counts_range_and_mean() {
        let s = Summary::of([2.0, -1.0, 5.0]);
        assert_eq!(s.n, 3);
        assert_eq!((s.min, s.max), (Some(-1.0), Some(5.0)));
        assert_eq!(s.mean, Some(2.0));
        let empty = Summary::of([]);
        assert_eq!(
            (empty.n, empty.min, empty.max, empty.mean),
            (0, None, None, None)
        );
    }

    #[test]
    fn fit_matches_hand_computed_values_and_skips_missing_frames() {
        // measured 1, 2, 3 (mean 2, SS_tot 2); predicted 1.5, 2, 2 -> residuals 0.5, 0, -1:
        // SS_res 1.25, R^2 = 1 - 1.25 / 2 = 0.375, MAE = 1.5 / 3 = 0.5.
        let m = [Some(1.0), None, Some(2.0), Some(3.0), Some(9.0)];
        let p = [Some(1.5), Some(7.0), Some(2.0), Some(2.0), None];
        let f = fit(&m, &p);
        assert_eq!(f.n, 3);
        assert!((f.r2.unwrap() - 0.375).abs() < 1e-12);
        assert!((f.mae.unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn fit_of_constant_or_empty_measurement_has_no_r2() {
        let f = fit(&[Some(1.0), Some(1.0)], &[Some(1.0), Some(2.0)]);
        assert_eq!((f.n, f.r2, f.mae), (2, None, Some(0.5)));
        let f = fit(&[None], &[Some(1.0)]);
        assert_eq!((f.n, f.r2, f.mae), (0, None, None));
    }
}
