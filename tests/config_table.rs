//! Bad configuration, as a table over every key: the serialised preset of each sensor is walked and
//! every leaf perturbed (a value of the wrong type, a negative number, zero, NaN, infinity, an array
//! of the wrong length, an unknown choice), each written alone into a file and loaded through
//! `Config::load`, the loader `--config` uses. Each must be a one-line error that names the key's
//! dotted path, unless the allow-list below says why that value is legitimately accepted. A value
//! that breaks a relation between two keys of one table (`min_height_m < max_height_m`,
//! `confirm_hits ≤ confirm_frames`) may be reported at the other key, quoting this one as
//! `name = value`.

use startrack::{Config, Sensor};

/// A perturbation of a leaf: its name and the TOML text of the new value.
type Perturbation = (&'static str, String);

/// Values accepted on purpose: (dotted key, or a prefix ending in `*`; perturbation; why).
const ACCEPTED: &[(&str, &str, &str)] = &[
    (
        "area.*",
        "negative",
        "a corner coordinate: any finite value below the other corner's",
    ),
    (
        "area.*",
        "zero",
        "a corner coordinate: any finite value below the other corner's",
    ),
    (
        "sensor.forward_axis",
        "negative",
        "a component: the vector must be finite and non-zero",
    ),
    (
        "sensor.forward_axis",
        "zero",
        "a component: the vector must be finite and non-zero",
    ),
    (
        "ground.initial_plane",
        "negative",
        "a coefficient: the normal must be non-zero",
    ),
    (
        "ground.initial_plane",
        "zero",
        "a coefficient: the normal must be non-zero",
    ),
    ("ground.seed", "zero", "any u64 seeds the RANSAC sampler"),
    (
        "tracker.noise.depth_axis",
        "negative",
        "a component: the vector must be finite and non-zero",
    ),
    (
        "tracker.noise.depth_axis",
        "zero",
        "a component: the vector must be finite and non-zero",
    ),
    (
        "tracker.contour.silhouette_bins",
        "zero",
        "0 keeps the silhouette bins",
    ),
    (
        "ground.max_height_m",
        "integer",
        "a TOML integer is a number of metres",
    ),
    (
        "ground.cut_*",
        "integer",
        "a TOML integer is a number of metres",
    ),
    (
        "target.weights",
        "zero",
        "w_i = 0 leaves feature i out of the cost",
    ),
    (
        "target.min_length_m",
        "zero",
        "0 means the length derived from the robot",
    ),
    (
        "tracker.sigma_c",
        "zero",
        "process noise of the centre may be off",
    ),
    (
        "tracker.sigma_psi",
        "zero",
        "process noise of the heading may be off",
    ),
    (
        "tracker.sigma_r_m",
        "zero",
        "a noise term of the GP extent that may be off",
    ),
    (
        "tracker.forgetting_per_s",
        "zero",
        "η = 0: the extent is not forgotten",
    ),
    (
        "tracker.tolerance",
        "zero",
        "0: the iterated EKF runs max_iterations times",
    ),
    (
        "tracker.heading_min_speed_mps",
        "zero",
        "0: heading from any motion",
    ),
    (
        "tracker.max_coast_s",
        "zero",
        "0: a track ends at its first missed frame",
    ),
    (
        "tracker.contour.min_height_m",
        "zero",
        "the band may start at the fitted floor",
    ),
    (
        "tracker.contour.min_height_m",
        "negative",
        "the band may start below the fitted floor",
    ),
    (
        "tracker.contour.gate_std_factor",
        "zero",
        "0: the fixed gate_m alone",
    ),
    (
        "tracker.manager.cost_weight",
        "zero",
        "0: association by distance alone",
    ),
    (
        "tracker.manager.speed_margin_m",
        "zero",
        "0: the speed gate without margin",
    ),
    (
        "tracker.manager.replace_after_s",
        "zero",
        "0: a lost robot track is replaced at once",
    ),
    (
        "tracker.manager.moved_m",
        "zero",
        "0: any confirmed track may be the robot",
    ),
    (
        "tracker.manager.start_moved_m",
        "zero",
        "0: no start rule, a track must move `moved_m` to be told from a look-alike",
    ),
];

fn perturbations(value: &toml::Value) -> Vec<Perturbation> {
    use toml::Value;
    let mut p: Vec<Perturbation> = Vec::new();
    match value {
        Value::Float(_) => {
            p.push(("string", "\"x\"".into()));
            p.push(("bool", "true".into()));
            p.push(("negative", "-1.0".into()));
            p.push(("zero", "0.0".into()));
            p.push(("nan", "nan".into()));
            p.push(("infinite", "inf".into()));
        }
        Value::Integer(_) => {
            p.push(("string", "\"x\"".into()));
            p.push(("fraction", "1.5".into()));
            p.push(("negative", "-1".into()));
            p.push(("zero", "0".into()));
        }
        Value::Boolean(_) => {
            p.push(("string", "\"x\"".into()));
            p.push(("integer", "1".into()));
        }
        Value::String(_) => {
            p.push(("integer", "1".into()));
            p.push(("unknown choice", "\"no-such-choice\"".into()));
        }
        Value::Array(a) => {
            p.push(("string", "\"x\"".into()));
            p.push(("too short", "[]".into()));
            let longer: Vec<String> = a.iter().chain(a.first()).map(|v| v.to_string()).collect();
            p.push(("too long", format!("[{}]", longer.join(", "))));
        }
        Value::Table(_) | Value::Datetime(_) => {}
    }
    p
}

/// Every leaf of `table` with its dotted path; the elements of arrays of numbers as `key[i]`.
fn leaves(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaves(&path, t, out),
            _ => out.push((path, v.clone())),
        }
    }
}

/// A TOML file setting only `path` (dotted, `key[i]` for an element of an array in `base`).
fn file_setting(path: &str, base: &toml::Value, value: &str) -> String {
    let (path, index) = match path.split_once('[') {
        Some((p, i)) => (p, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
        None => (path, None),
    };
    let (table, key) = path.rsplit_once('.').expect("every key is in a table");
    let value = match (index, base) {
        (Some(i), toml::Value::Array(a)) => {
            let items: Vec<String> = a
                .iter()
                .enumerate()
                .map(|(j, v)| {
                    if j == i {
                        value.to_string()
                    } else {
                        v.to_string()
                    }
                })
                .collect();
            format!("[{}]", items.join(", "))
        }
        _ => value.to_string(),
    };
    format!("[{table}]\n{key} = {value}\n")
}

fn accepted(key: &str, perturbation: &str) -> Option<&'static str> {
    ACCEPTED.iter().find_map(|&(k, p, why)| {
        let key_matches = match k.strip_suffix('*') {
            Some(prefix) => key.starts_with(prefix),
            None => key == k,
        };
        (key_matches && p == perturbation).then_some(why)
    })
}

#[test]
fn every_key_refuses_nonsense_with_one_line_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    let mut failures = Vec::new();
    let mut cases = 0;
    let mut allowed_used = std::collections::BTreeSet::new();
    for sensor in [Sensor::Cube1, Sensor::D435i] {
        let preset: toml::Table = toml::from_str(&Config::preset(sensor).to_toml()).unwrap();
        let mut all = Vec::new();
        leaves("", &preset, &mut all);
        assert!(all.len() > 50, "{} leaves", all.len());
        let mut targets: Vec<(String, toml::Value, toml::Value)> = Vec::new();
        for (path, value) in &all {
            targets.push((path.clone(), value.clone(), value.clone()));
            if let toml::Value::Array(a) = value {
                for (i, v) in a.iter().enumerate() {
                    targets.push((format!("{path}[{i}]"), v.clone(), value.clone()));
                }
            }
        }
        for (path, value, base) in &targets {
            if path == "sensor.kind" {
                // Another sensor's name is a mismatch error of its own (tests/cli.rs).
                continue;
            }
            for (what, text) in perturbations(value) {
                let toml_text = file_setting(path, base, &text);
                std::fs::write(&file, &toml_text).unwrap();
                cases += 1;
                let key = path.split('[').next().unwrap();
                match Config::load(sensor, Some(&file)) {
                    Err(e) => {
                        let e = e.to_string();
                        let (table, leaf) = key.rsplit_once('.').unwrap();
                        let names = e.contains(key)
                            || (e.contains(&format!("`{table}."))
                                && e.contains(&format!("{leaf} = ")));
                        if e.lines().count() != 1 || !names {
                            failures.push(format!(
                                "{sensor} {path} = {text} ({what}): error does not name `{key}` \
                                 on one line: {e}"
                            ));
                        }
                    }
                    Ok(_) => match accepted(key, what) {
                        Some(_) => {
                            allowed_used.insert((key.to_string(), what));
                        }
                        None => {
                            failures.push(format!("{sensor} {path} = {text} ({what}): accepted"))
                        }
                    },
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {cases} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // Every allow-list entry is needed: an entry that no longer matches anything is stale.
    for &(k, p, _) in ACCEPTED {
        assert!(
            allowed_used.iter().any(
                |(key, what)| *what == p && accepted(key, what).is_some() && {
                    k.strip_suffix('*')
                        .map_or(key == k, |pre| key.starts_with(pre))
                }
            ),
            "allow-list entry ({k}, {p}) matched nothing"
        );
    }
}
