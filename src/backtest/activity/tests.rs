use super::*;
use approx::assert_abs_diff_eq;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `days` days of `n` stocks' returns, each uniform in [-2%, 2%].
fn random_returns(days: usize, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..days)
        .map(|_| (0..n).map(|_| rng.random_range(-0.02..0.02)).collect())
        .collect()
}

fn dot(w: &[f64], r: &[f64]) -> f64 {
    w.iter().zip(r).map(|(w, r)| w * r).sum()
}

/// The R² of the simple regression of `y` on `x` with an intercept, by its closed form
/// `S_xy^2 / (S_xx S_yy)` from two passes over the data.
fn simple_r2(x: &[f64], y: &[f64]) -> f64 {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (mx, my) = (mean(x), mean(y));
    let s = |a: &[f64], ma: f64, b: &[f64], mb: f64| {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - ma) * (b - mb))
            .sum::<f64>()
    };
    s(x, mx, y, my).powi(2) / (s(x, mx, x, mx) * s(y, my, y, my))
}

#[test]
fn a_constant_weight_portfolio_has_r2_one() {
    let w = [0.3, -0.2, 0.5];
    let mut sums = ActivitySums::new(3);
    for r in random_returns(60, 3, 1) {
        sums.push(&r, &w, dot(&w, &r), None);
    }
    let activity = sums.summary();
    assert_abs_diff_eq!(activity.static_r2.unwrap(), 1.0, epsilon = 1e-12);
    assert!(activity.is_static);
    assert_eq!(activity.days, 60);
    for sd in &activity.weight_sd {
        assert_abs_diff_eq!(*sd, 0.0, epsilon = 1e-15);
    }
    assert_eq!(activity.saturated_share, None);
}

#[test]
fn three_days_of_one_stock_by_hand() {
    // r = 0, 1%, 2% and g = 1%, 0, 2%: in percent the centred values are x = -1, 0, 1 and
    // y = 0, -1, 1, so S_xy = 1, S_xx = 2, S_yy = 2 and R² = 1 / (2 * 2) = 0.25.
    let mut sums = ActivitySums::new(1);
    for (r, g) in [(0.0, 0.01), (0.01, 0.0), (0.02, 0.02)] {
        sums.push(&[r], &[1.0], g, None);
    }
    assert_abs_diff_eq!(sums.static_r2().unwrap(), 0.25, epsilon = 1e-12);
    assert!(!sums.summary().is_static);
}

#[test]
fn weights_that_follow_yesterday_s_sign_are_not_a_fixed_portfolio() {
    // All in when yesterday's return was positive, all out otherwise: the gross return is
    // w_t r_t, which no fixed weight on r_t earns. With independent, symmetric returns the R²
    // is about E[w]^2 E[r^2]^2 / (E[w] E[r^2] E[r^2]) = E[w] = 1/2.
    let returns = random_returns(500, 1, 2);
    let mut sums = ActivitySums::new(1);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for t in 1..returns.len() {
        let w = if returns[t - 1][0] > 0.0 { 1.0 } else { 0.0 };
        let r = returns[t][0];
        sums.push(&[r], &[w], w * r, None);
        x.push(r);
        y.push(w * r);
    }
    let r2 = sums.static_r2().unwrap();
    assert_abs_diff_eq!(r2, simple_r2(&x, &y), epsilon = 1e-12);
    assert!(r2 > 0.3 && r2 < 0.7, "{r2}");
    assert!(!sums.summary().is_static);
    // Weights of 0 and 1 about half the days each: a standard deviation of about 1/2.
    let sd = sums.weight_sd()[0];
    assert!((sd - 0.5).abs() < 0.01, "{sd}");
}

#[test]
fn a_fit_that_means_nothing_is_not_reported() {
    // Two days of three stocks: any returns fit exactly.
    let mut few = ActivitySums::new(3);
    for r in random_returns(2, 3, 3) {
        few.push(&r, &[0.2, 0.3, 0.5], r[0], None);
    }
    assert_eq!(few.static_r2(), None);
    assert!(!few.summary().is_static);
    // A gross return that never varies (cash).
    let mut cash = ActivitySums::new(2);
    for r in random_returns(30, 2, 4) {
        cash.push(&r, &[0.0, 0.0], 0.0, None);
    }
    assert_eq!(cash.static_r2(), None);
    assert_eq!(ActivitySums::new(2).static_r2(), None);
    assert_eq!(ActivitySums::new(2).summary().mean_weight_sd, None);
    // The sums of a record written before they were kept: no day, no stock.
    let none = ActivitySums::default().summary();
    assert_eq!((none.static_r2, none.saturated_share), (None, None));
    assert!(none.weight_sd.is_empty() && !none.is_static);
}

#[test]
fn a_stock_that_never_moves_or_copies_another_is_left_out_of_the_fit() {
    // Stock B never moves, stock C is twice stock A: only A is a regressor, and constant
    // weights still give R² = 1; the simple regression on A alone gives the same R² for
    // weights that switch.
    let returns = random_returns(40, 1, 5);
    let mut fixed = ActivitySums::new(3);
    let mut switching = ActivitySums::new(3);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (t, r) in returns.iter().enumerate() {
        let day = [r[0], 0.0, 2.0 * r[0]];
        fixed.push(&day, &[0.5, 0.25, 0.25], 0.5 * r[0] + 0.5 * r[0], None);
        let w = (t % 3) as f64 / 2.0;
        switching.push(&day, &[w, 0.0, 0.0], w * r[0], None);
        x.push(r[0]);
        y.push(w * r[0]);
    }
    assert_abs_diff_eq!(fixed.static_r2().unwrap(), 1.0, epsilon = 1e-12);
    assert_abs_diff_eq!(
        switching.static_r2().unwrap(),
        simple_r2(&x, &y),
        epsilon = 1e-12
    );
}

#[test]
fn weight_spread_by_hand() {
    // A holds 0.2, 0.4, 0.2, 0.4: mean 0.3, deviations +-0.1, standard deviation 0.1.
    // B holds 0.5 every day: 0.
    let mut sums = ActivitySums::new(2);
    for a in [0.2, 0.4, 0.2, 0.4] {
        sums.push(&[0.01, -0.01], &[a, 0.5], 0.0, None);
    }
    let activity = sums.summary();
    assert_abs_diff_eq!(activity.weight_sd[0], 0.1, epsilon = 1e-15);
    assert_abs_diff_eq!(activity.weight_sd[1], 0.0, epsilon = 1e-15);
    assert_abs_diff_eq!(activity.mean_weight_sd.unwrap(), 0.05, epsilon = 1e-15);
    assert_abs_diff_eq!(activity.max_weight_sd.unwrap(), 0.1, epsilon = 1e-15);
    // Gross exposures 0.7, 0.9, 0.7, 0.9: mean 0.8, standard deviation 0.1.
    assert_abs_diff_eq!(activity.exposure_mean.unwrap(), 0.8, epsilon = 1e-15);
    assert_abs_diff_eq!(activity.exposure_sd.unwrap(), 0.1, epsilon = 1e-15);
    // Short weights count by their size.
    let mut short = ActivitySums::new(2);
    short.push(&[0.0, 0.0], &[-0.25, 0.5], 0.0, None);
    assert_eq!(short.exposure(), Some((0.75, 0.0)));
    assert_eq!(ActivitySums::new(2).exposure(), None);
}

#[test]
fn saturated_days_by_hand() {
    // Saturated: 0.9995 (within 1e-3 of 1) and -0.9992 (of -1); not: 0.998, and 0.5 / -0.2.
    let actions: [&[f64]; 4] = [&[0.9995, 0.0], &[0.5, -0.2], &[0.1, -0.9992], &[0.998, 0.0]];
    let mut sums = ActivitySums::new(2);
    for action in actions {
        sums.push(&[0.0, 0.0], &[0.5, 0.5], 0.0, Some(action));
    }
    assert_eq!(sums.saturated_share(), Some(0.5));
    assert!(is_saturated(&[1.0]) && is_saturated(&[-1.0]) && !is_saturated(&[0.99]));
    assert_eq!(sums.summary().cells()[6], "50.00%");
}

#[test]
fn merged_parts_have_the_activity_of_all_their_days() {
    // Switching weights over 3 stocks, 90 days summed at once and as parts of 50 and 40 days.
    let returns = random_returns(90, 3, 6);
    let day = |t: usize| {
        let w = [0.1 * (t % 4) as f64, 0.3, 0.5 - 0.1 * (t % 3) as f64];
        let action = [if t.is_multiple_of(5) { 1.0 } else { 0.2 }, 0.0, 0.0];
        (w, dot(&w, &returns[t]), action)
    };
    let mut whole = ActivitySums::new(3);
    let mut parts = [ActivitySums::new(3), ActivitySums::new(3)];
    for t in 0..90 {
        let (w, g, action) = day(t);
        whole.push(&returns[t], &w, g, Some(&action));
        parts[usize::from(t >= 50)].push(&returns[t], &w, g, Some(&action));
    }
    let merged = ActivitySums::default()
        .merge(&parts[0])
        .merge(&ActivitySums::new(3))
        .merge(&parts[1]);
    let (a, b) = (whole.summary(), merged.summary());
    assert_eq!(b.days, 90);
    assert_abs_diff_eq!(a.static_r2.unwrap(), b.static_r2.unwrap(), epsilon = 1e-12);
    for (x, y) in a.weight_sd.iter().zip(&b.weight_sd) {
        assert_abs_diff_eq!(x, y, epsilon = 1e-14);
    }
    let (exposure, merged_exposure) = (a.exposure_mean.unwrap(), b.exposure_mean.unwrap());
    assert_abs_diff_eq!(exposure, merged_exposure, epsilon = 1e-14);
    assert_abs_diff_eq!(
        a.exposure_sd.unwrap(),
        b.exposure_sd.unwrap(),
        epsilon = 1e-14
    );
    // Every fifth day of 90 is saturated.
    assert_eq!(b.saturated_share, Some(18.0 / 90.0));
    assert!(a.static_r2.unwrap() < 0.99);
}

#[test]
fn cells_and_csv_fields_show_each_figure() {
    let activity = Activity {
        days: 10,
        static_r2: Some(0.999_994),
        is_static: true,
        mean_weight_sd: Some(0.0125),
        max_weight_sd: Some(0.05),
        weight_sd: vec![0.05, 0.0],
        exposure_mean: Some(0.75),
        exposure_sd: Some(0.125),
        saturated_share: None,
    };
    assert_eq!(
        activity.cells(),
        ["0.99999", "static", "1.25%", "5.00%", "75.00%", "12.50%", "-"].map(String::from)
    );
    assert_eq!(
        activity.csv_fields(),
        "0.999994,true,0.0125,0.05,0.75,0.125,"
    );
    assert_eq!(
        activity_csv_header("test_"),
        "test_static_r2,test_static,test_mean_weight_sd,test_max_weight_sd,\
         test_exposure_mean,test_exposure_sd,test_saturated_share"
    );
}

#[test]
fn a_record_written_before_the_exposure_was_kept_has_none() {
    let mut sums = ActivitySums::new(1);
    sums.push(&[0.01], &[0.5], 0.005, None);
    let mut json = serde_json::to_value(&sums).unwrap();
    let fields = json.as_object_mut().unwrap();
    for key in ["exposure_days", "exposure_mean", "exposure_squares"] {
        assert!(fields.remove(key).is_some(), "{key}");
    }
    let old: ActivitySums = serde_json::from_value(json).unwrap();
    let activity = old.summary();
    assert_eq!((activity.exposure_mean, activity.exposure_sd), (None, None));
    assert_eq!(activity.weight_sd, sums.summary().weight_sd);
}
