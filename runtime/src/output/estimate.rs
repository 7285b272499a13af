//! How much a run will write, before it starts: rows per output sample and
//! table times the samples the output grid will give, at a generous width
//! per number (the tables write shortest round-trip digits: at most 24
//! characters, typically 17–20 for a moving coordinate). On the bundled
//! runs it is 1.24–1.26× what they write (falling-5kg: 4.9 kB estimated
//! against 3.9 kB written per sample; `tests/tests/output_estimate.rs`),
//! 1.22–1.29× with `nodes.csv` coarsened (`[output] nodes`,
//! `interior_stride`: only the points selected are counted). A deploying
//! tether's nodes and elements are each counted for the share of the run
//! they exist in (its programme, sampled at 4096 times): 1.37× on the
//! bundled crane, 1.53× coarsened (its deployment.csv is counted wide).

/// Times the deployer's programme is sampled at to average its node count.
const PROGRAMME_SAMPLES: usize = 4096;

use std::path::Path;

use tros_spec::{NodeSelection, System};

/// For a deploying tether, the share of the run for which its material
/// node `k` (and element `k`) exists: `exists[k − 1]`, from the programme
/// sampled at [`PROGRAMME_SAMPLES`] times (node `k` exists while
/// `s(t) ≥ k·l`). Empty without a deployer.
fn existence_shares(system: &System) -> Vec<f64> {
    let Some(d) = system.deployers.first() else {
        return Vec::new();
    };
    let Some(p) = d.law.programme() else {
        // A brake's payout follows from the motion: bounded by the store.
        return vec![1.0; d.capacity];
    };
    let t_end = system.solver.t_end;
    // counts[n]: samples with n nodes deployed
    let mut counts = vec![0usize; d.capacity + 1];
    for i in 0..PROGRAMME_SAMPLES {
        let t = t_end * (i as f64 + 0.5) / PROGRAMME_SAMPLES as f64;
        let n = (p.length(t) / d.element_length)
            .floor()
            .clamp(0.0, d.capacity as f64);
        counts[n as usize] += 1;
    }
    // share of samples with at least k nodes, k = 1 … capacity
    let mut at_least = vec![0.0; d.capacity];
    let mut above = 0usize;
    for k in (1..=d.capacity).rev() {
        above += counts[k];
        at_least[k - 1] = above as f64 / PROGRAMME_SAMPLES as f64;
    }
    at_least
}

/// The estimate of a run's outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeEstimate {
    /// Output samples the grid gives (0, every interval, the shape times,
    /// t_end).
    pub samples: u64,
    /// Bytes of all tables together.
    pub bytes: u64,
    /// Bytes of one sample's rows.
    pub bytes_per_sample: u64,
    /// `nodes.csv`'s share of `bytes`.
    pub node_bytes: u64,
    /// Points `nodes.csv` writes per sample.
    pub node_points: u64,
}

/// Characters a number takes in the tables, with its comma: the estimate
/// assumes 20 (shortest round-trip digits of a double with sign, point and
/// at most 17 significant digits; exponents only for tiny or huge values).
const NUMBER: u64 = 20;

/// Estimates the tables of a run of `system` (`samples` from the output
/// grid).
pub fn estimate(system: &System, samples: u64) -> SizeEstimate {
    estimate_with(system, samples, &system.output.nodes)
}

/// [`estimate`] with `nodes` selecting the points of `nodes.csv`.
fn estimate_with(system: &System, samples: u64, nodes: &NodeSelection) -> SizeEstimate {
    let name_bytes =
        |names: &mut dyn Iterator<Item = &str>| -> u64 { names.map(|n| n.len() as u64 + 1).sum() };
    let n_points = system.points.len() as u64;
    // t, name, 2·dims numbers, the missing components as `0,`, newline
    let dims = system.dimensions.min(3) as u64;
    // only the points `[output] nodes` / `interior_stride` select, a
    // deploying tether's at the share of them that exists on average
    let written = nodes.points(system);
    let shares = existence_shares(system);
    let weight = |p: usize| match system.deployers.first() {
        Some(d) if (d.first_point..d.first_point + d.capacity).contains(&p) => {
            shares[p - d.first_point]
        }
        _ => 1.0,
    };
    let node_row = (NUMBER + 2 * dims * NUMBER + (6 - 2 * dims) * 2 + 1) as f64;
    let node_bytes = written
        .iter()
        .map(|&p| weight(p) * (node_row + system.points[p].name.len() as f64 + 1.0))
        .sum::<f64>()
        .ceil() as u64;
    let element_exists = |e: usize| match system.deployers.first() {
        Some(d) if (d.first_element..d.first_element + d.capacity).contains(&e) => {
            shares[e - d.first_element]
        }
        _ => 1.0,
    };
    let element_bytes = system
        .elements
        .iter()
        .enumerate()
        .map(|(e, el)| element_exists(e) * ((4 * NUMBER + 1) as f64 + el.name.len() as f64 + 1.0))
        .sum::<f64>()
        .ceil() as u64;
    let body = !system.bodies.is_empty();
    let mut per = node_bytes + element_bytes + 13 * NUMBER;
    if !system.deployers.is_empty() {
        // deployment.csv: t, eight figures, the node count
        per += 10 * NUMBER;
    }
    if body {
        // energy momentum columns, body.csv, orbital.csv, libration.csv
        per += 6 * NUMBER + 21 * NUMBER;
        per += n_points * (4 * NUMBER + 1)
            + name_bytes(&mut system.points.iter().map(|p| p.name.as_str()));
        per += system.tethers.len() as u64 * (5 * NUMBER + 16);
    }
    SizeEstimate {
        samples,
        bytes: per.saturating_mul(samples),
        bytes_per_sample: per,
        node_bytes: node_bytes.saturating_mul(samples),
        node_points: written.iter().map(|&p| weight(p)).sum::<f64>().round() as u64,
    }
}

/// An `[output] interior_stride` (the smallest, but for the odd byte of
/// node names) under which the estimate of a run of `system` (`samples`
/// from the output grid) is at most `target` bytes, the rest of the spec's
/// node selection kept; `None` when no stride does (a stride of a tether's
/// element count already leaves only its ends).
pub fn stride_to_fit(system: &System, samples: u64, target: u64) -> Option<usize> {
    let at = |k: usize| {
        let nodes = NodeSelection {
            interior_stride: k,
            ..system.output.nodes.clone()
        };
        estimate_with(system, samples, &nodes).bytes
    };
    let most = system
        .tethers
        .iter()
        .map(|t| t.elements.len())
        .max()
        .unwrap_or(1)
        .max(1);
    if at(most) > target {
        return None;
    }
    // the estimate falls as the stride grows (fewer interior nodes; only the
    // lengths of their names can go the other way, by a byte): bisect, `hi`
    // always fitting
    let (mut lo, mut hi) = (system.output.nodes.interior_stride.max(1), most);
    if at(lo) <= target {
        return Some(lo);
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if at(mid) <= target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Bytes available to this user on the file system that will hold `dir`
/// (measured at its nearest existing ancestor), if that can be told.
pub fn available_space(dir: &Path) -> Option<u64> {
    let mut p = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    loop {
        if p.exists() {
            return fs4::available_space(p).ok();
        }
        p = match p.parent() {
            Some(q) if !q.as_os_str().is_empty() => q,
            _ => Path::new("."),
        };
    }
}

/// `bytes` for people: 1.5 GB, 320 MB, 12 kB.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.0} kB", b / 1e3)
    } else {
        format!("{bytes} B")
    }
}
