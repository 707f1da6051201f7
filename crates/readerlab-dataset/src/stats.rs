//! LeRobot's feature statistics: per episode (the `stats/<feature>/<stat>` columns of the
//! episode metadata) and over the whole set (`meta/stats.json`), aggregated as LeRobot's
//! `aggregate_stats` does.

use readerlab_tasks::Trajectory;
use serde_json::{Value, json};

use crate::data::{FEATURES, timestamp};

/// The statistics of every feature, in LeRobot's order.
pub(crate) const STATS: [&str; 10] = ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"];
const QUANTILES: [f64; 5] = [0.01, 0.10, 0.50, 0.90, 0.99];

/// What `min` and `max` are written as: they keep the feature's dtype (booleans as booleans).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Kind {
    Float,
    Int,
    Bool,
}

pub(crate) fn kind(dtype: &str) -> Kind {
    match dtype {
        "bool" => Kind::Bool,
        "int64" => Kind::Int,
        _ => Kind::Float,
    }
}

/// One feature's statistics, element by element (one element for a scalar feature).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct FeatureStats {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    pub count: usize,
    /// q01, q10, q50, q90, q99.
    pub quantiles: [Vec<f64>; 5],
}

/// The statistics of `rows` rows of `width` elements, `value(row, element)`: the population
/// standard deviation (numpy's default, as LeRobot's `compute_episode_stats`) and exact
/// quantiles, interpolated linearly between order statistics (numpy's default method; LeRobot
/// estimates them from a histogram, so its values differ slightly).
fn feature(rows: usize, width: usize, value: impl Fn(usize, usize) -> f64) -> FeatureStats {
    let mut s = FeatureStats { min: vec![], max: vec![], mean: vec![], std: vec![], count: rows, quantiles: Default::default() };
    for j in 0..width {
        let mut column: Vec<f64> = (0..rows).map(|i| value(i, j)).collect();
        let n = column.len() as f64;
        let mean = column.iter().sum::<f64>() / n;
        let variance = column.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        column.sort_by(f64::total_cmp);
        s.min.push(column.first().copied().unwrap_or(f64::NAN));
        s.max.push(column.last().copied().unwrap_or(f64::NAN));
        s.mean.push(mean);
        s.std.push(variance.sqrt());
        for (q, out) in QUANTILES.iter().zip(s.quantiles.iter_mut()) {
            out.push(quantile(&column, *q));
        }
    }
    s
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let position = q * (sorted.len() - 1) as f64;
    let (low, high) = (position.floor() as usize, position.ceil() as usize);
    sorted[low] + (sorted[high] - sorted[low]) * (position - low as f64)
}

/// The statistics of every data feature of one episode, in [`FEATURES`] order.
pub(crate) fn episode(t: &Trajectory, episode: usize, first_index: usize, period: f64) -> Vec<FeatureStats> {
    let (l, obs, act) = (t.len(), t.observation_size, t.action_size);
    let flag = |b: bool| f64::from(u8::from(b));
    FEATURES
        .iter()
        .map(|&(name, _)| match name {
            "observation.state" => feature(l, obs, |i, j| t.observations[i * obs + j] as f64),
            "next.observation.state" => feature(l, obs, |i, j| t.observations[(i + 1) * obs + j] as f64),
            "action" => feature(l, act, |i, j| t.actions[i * act + j] as f64),
            "next.reward" => feature(l, 1, |i, _| t.rewards[i]),
            "next.done" => feature(l, 1, |i, _| flag(i + 1 == l)),
            "next.truncated" => feature(l, 1, |i, _| flag(t.truncated && i + 1 == l)),
            "timestamp" => feature(l, 1, |i, _| timestamp(i, period) as f64),
            "frame_index" => feature(l, 1, |i, _| i as f64),
            "episode_index" => feature(l, 1, |_, _| episode as f64),
            "index" => feature(l, 1, |i, _| (first_index + i) as f64),
            _ => feature(l, 1, |_, _| 0.0),
        })
        .collect()
}

/// The set's statistics from its episodes', as LeRobot's `aggregate_feature_stats`: min and max
/// elementwise, the mean weighted by count, the pooled standard deviation, and the quantiles as
/// count-weighted means of the episodes' (so approximate).
pub(crate) fn aggregate(episodes: &[Vec<FeatureStats>]) -> Vec<FeatureStats> {
    let Some(first) = episodes.first() else { return Vec::new() };
    (0..first.len())
        .map(|f| {
            let parts: Vec<&FeatureStats> = episodes.iter().map(|e| &e[f]).collect();
            let width = parts[0].mean.len();
            let count: usize = parts.iter().map(|p| p.count).sum();
            let n = count as f64;
            let weighted = |get: &dyn Fn(&FeatureStats) -> &Vec<f64>, j: usize| parts.iter().map(|p| get(p)[j] * p.count as f64).sum::<f64>() / n;
            let mean: Vec<f64> = (0..width).map(|j| weighted(&|p| &p.mean, j)).collect();
            let std = (0..width)
                .map(|j| (parts.iter().map(|p| (p.std[j].powi(2) + (p.mean[j] - mean[j]).powi(2)) * p.count as f64).sum::<f64>() / n).sqrt())
                .collect();
            let mut quantiles: [Vec<f64>; 5] = Default::default();
            for (k, q) in quantiles.iter_mut().enumerate() {
                *q = (0..width).map(|j| weighted(&|p| &p.quantiles[k], j)).collect();
            }
            FeatureStats {
                min: (0..width).map(|j| parts.iter().map(|p| p.min[j]).fold(f64::INFINITY, f64::min)).collect(),
                max: (0..width).map(|j| parts.iter().map(|p| p.max[j]).fold(f64::NEG_INFINITY, f64::max)).collect(),
                mean,
                std,
                count,
                quantiles,
            }
        })
        .collect()
}

/// `min` or `max` in the feature's own dtype.
pub(crate) fn typed(values: &[f64], kind: Kind) -> Value {
    match kind {
        Kind::Float => json!(values),
        Kind::Int => json!(values.iter().map(|&v| v as i64).collect::<Vec<_>>()),
        Kind::Bool => json!(values.iter().map(|&v| v != 0.0).collect::<Vec<_>>()),
    }
}

/// `meta/stats.json`: `{feature: {stat: [values]}}` for every data feature.
pub(crate) fn to_json(stats: &[FeatureStats]) -> Value {
    let mut out = serde_json::Map::new();
    for (&(name, dtype), s) in FEATURES.iter().zip(stats) {
        let kind = kind(dtype);
        let mut entry = serde_json::Map::new();
        entry.insert("min".into(), typed(&s.min, kind));
        entry.insert("max".into(), typed(&s.max, kind));
        entry.insert("mean".into(), json!(s.mean));
        entry.insert("std".into(), json!(s.std));
        entry.insert("count".into(), json!([s.count]));
        for (stat, q) in STATS[5..].iter().zip(&s.quantiles) {
            entry.insert((*stat).into(), json!(q));
        }
        out.insert(name.into(), Value::Object(entry));
    }
    Value::Object(out)
}
